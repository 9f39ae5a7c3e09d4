"""The hidden-fault suite of benchmark Step II, drawn from a secret seed.

Version 3 (``hidden-v3``). The secret seed draws

* one run per fault group (valve, servomotor, positioner, external), each with one fault of that group, its
  strength, an abrupt or incipient development, sometimes an end inside the run; with ``fault_runs`` other than
  :data:`DEFAULT_FAULT_RUNS`, the groups in turn (every group once per round of four, the groups of the last,
  short round drawn);
* between :data:`FAULT_FREE_RUNS` fault-free runs (per four faulty runs, see :func:`fault_free_range`), alike in
  every other way: same length, zone and inputs, a noise seed of their own;
* the order of all the runs, and their names (random tokens).

The onset of each fault is uniform over the run, from :data:`MIN_LEAD_S` after t_on to :data:`MIN_FAULT_S` before
the end, so the fault-free lead-in is drawn too. A detector that raises its alarm at a fixed time, without reading
a signal, then detects a faulty run only when the onset fell before that time, and alarms on every fault-free run:
it detects at most the share of runs it alarms on without a fault, its share at chance
(``benchmarks/hidden_clock.py`` measures it over many secret seeds). Versions 1 and 2 (the same draw on two kernel
revisions) drew no fault-free run and no onset in the first 300 s of the zone: on 1500 s runs a clock at 1200 s
detected all four faults in 27 of 30 draws, and nothing showed that for chance.

What is published and what is kept in the key file is :mod:`damadics_bench.dataset.hidden`.
"""

from __future__ import annotations

import secrets

import numpy as np

from ..errors import DatasetError
from ..faults.catalogue import FAULTS, GROUPS, STEP1_T_ON_S
from .schema import scenario_from_dict
from .suites import DGEN_INPUTS

#: The version of the suite: a change that moves its numbers bumps it (and the key files say which it was). Version 2
#: was the draw of version 1 on kernel revision 2 (the chamber pressure from the gas law).
HIDDEN_SUITE_VERSION = 3
HIDDEN_SUITE = f"hidden-v{HIDDEN_SUITE_VERSION}"
#: Run names are random letters; no 'f', so a name can never read like a fault id.
_TOKEN_LETTERS = list("abcdeghjkmnpqrstuvwxyz")
#: Runs with a fault in a suite unless told: one per fault group.
DEFAULT_FAULT_RUNS = len(GROUPS)
#: Most runs with a fault in a suite (run names are 8 random letters, drawn again on a clash).
MAX_FAULT_RUNS = 1000
#: Fewest and most fault-free runs (both included) beside the :data:`DEFAULT_FAULT_RUNS` faulty ones; other
#: numbers of faulty runs scale both (:func:`fault_free_range`).
FAULT_FREE_RUNS = (2, 4)
#: Shortest fault-free lead-in between t_on and an onset [s], and shortest fault time before the end of the run [s].
MIN_LEAD_S = 60.0
MIN_FAULT_S = 300.0
#: The shortest hidden run [s]: the set-up zone, the shortest lead-in and fault, and room for the onset to move.
MIN_DURATION_S = 1500.0


def _token(rng) -> str:
    return "H-" + "".join(rng.choice(_TOKEN_LETTERS, 8))


def _event(rng, group: str, t_on: float, duration_s: float) -> dict:
    """One fault of ``group``: its strength, onset (uniform over the run), development time and end."""
    candidates = [f for f in FAULTS if f.group == group and f.observable]
    fault = candidates[int(rng.integers(len(candidates)))]
    top = fault.limits[1] if fault.direction > 0 else -fault.limits[0]
    strength = round(float(rng.uniform(0.25, top)), 3)
    start = round(float(rng.uniform(t_on + MIN_LEAD_S, duration_s - MIN_FAULT_S)), 1)
    room = duration_s - start - 60.0  # an incipient fault reaches its strength a minute before the end at the latest
    longest = min(1800.0, 0.25 * duration_s, room)
    development = 0.0 if rng.random() < 0.5 or longest <= 60.0 else round(float(rng.uniform(60.0, longest)), 1)
    stop = None
    if rng.random() < 0.3 and start + development + 300.0 < duration_s - 60.0:
        stop = round(float(min(duration_s - 60.0, start + development + rng.uniform(300.0, 900.0))), 1)
    return {"fault": fault.id, "start_s": start, "strength": strength, "development_s": development,
            "direction": fault.direction, "stop_s": stop}


def fault_free_range(fault_runs: int = DEFAULT_FAULT_RUNS) -> tuple[int, int]:
    """Fewest and most fault-free runs (both included) beside ``fault_runs`` faulty ones: :data:`FAULT_FREE_RUNS`
    scaled from four faulty runs and rounded up, so the share of fault-free runs stays between a third and a half."""
    lo, hi = FAULT_FREE_RUNS
    return -(-lo * fault_runs // DEFAULT_FAULT_RUNS), -(-hi * fault_runs // DEFAULT_FAULT_RUNS)


def check_fault_runs(fault_runs) -> int:
    """``fault_runs`` as an int, or one clean error."""
    if isinstance(fault_runs, bool) or not isinstance(fault_runs, (int, np.integer)) \
            or not 1 <= fault_runs <= MAX_FAULT_RUNS:
        raise DatasetError(f"a hidden suite holds 1 to {MAX_FAULT_RUNS} runs with a fault, got {fault_runs!r}")
    return int(fault_runs)


def draw_hidden_suite(secret_seed: int, duration_s: float = 3600.0,
                      fault_runs: int = DEFAULT_FAULT_RUNS) -> tuple[list, dict, bytes]:
    """(scenarios, the truth of each run by run id, salt) of a hidden suite drawn from ``secret_seed``, with
    ``fault_runs`` runs that hold a fault (the groups in turn) and :func:`fault_free_range` fault-free ones.

    The default draws exactly what it drew before ``fault_runs`` existed: the same secret gives the same suite."""
    if duration_s < MIN_DURATION_S:
        raise DatasetError(f"hidden runs need at least {MIN_DURATION_S:g} s (set-up zone and room for a fault), got "
                           f"{duration_s:g}")
    fault_runs = check_fault_runs(fault_runs)
    rng, salt = _stream(secret_seed)
    lo, hi = fault_free_range(fault_runs)
    fault_free = int(rng.integers(lo, hi + 1))
    rounds, rest = divmod(fault_runs, len(GROUPS))
    groups = [*GROUPS] * rounds
    if rest:  # the last round is short: which groups it holds is drawn (only then, so the default stream is kept)
        groups += [GROUPS[int(i)] for i in sorted(rng.choice(len(GROUPS), rest, replace=False))]
    kinds = [*groups, *([None] * fault_free)]
    scenarios, key_runs = [], {}
    t_on = STEP1_T_ON_S
    bench = {"t_on_s": t_on, "t_hor_s": duration_s}
    for k in rng.permutation(len(kinds)):
        run_id = _token(rng)
        while run_id in key_runs:  # two random names alike: about 1 in 30 000 draws at the most runs (2000 names)
            run_id = _token(rng)
        seed = int(rng.integers(2**31))
        group = kinds[int(k)]
        events = [] if group is None else [_event(rng, group, t_on, duration_s)]
        scenarios.append(scenario_from_dict({
            "id": run_id, "duration_s": duration_s, "sample_time_s": 1.0, "seed": seed, "noise": True,
            "inputs": DGEN_INPUTS, "faults": events, "benchmark": bench,
        }, source=f"hidden suite [{run_id}]"))
        key_runs[run_id] = {"faults": events, "benchmark": bench}
    return scenarios, dict(sorted(key_runs.items())), salt


def _stream(secret_seed: int):
    """The random stream of a hidden suite and its secret salt, its first 32 bytes (the version is part of the seed:
    another version draws another suite from the same secret)."""
    rng = np.random.default_rng(np.random.SeedSequence([int(secret_seed), 0x5EC2E7, HIDDEN_SUITE_VERSION]))
    return rng, rng.bytes(32)


def suite_salt(secret_seed: int) -> bytes:
    """The secret salt of the suite drawn from ``secret_seed`` (keyed digests of its runs are made with it)."""
    return _stream(secret_seed)[1]


def new_secret_seed() -> int:
    """128 bits from the operating system: the default secret, too large to search."""
    return secrets.randbits(128)
