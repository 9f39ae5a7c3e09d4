"""The hidden-fault suite of benchmark Step II, drawn from a secret seed.

One run per fault group (valve, servomotor, positioner, external), each with one fault of that group at a random
start, strength and development time, and sometimes an end inside the run; run names are random tokens. What is
published and what is kept in the key file is :mod:`damadics_bench.dataset.hidden`.
"""

from __future__ import annotations

import secrets

import numpy as np

from ..errors import DatasetError
from ..faults.catalogue import FAULTS, GROUPS, STEP1_T_ON_S
from .schema import scenario_from_dict
from .suites import DGEN_INPUTS

#: Run names are random letters; no 'f', so a name can never read like a fault id.
_TOKEN_LETTERS = list("abcdeghjkmnpqrstuvwxyz")


def draw_hidden_suite(secret_seed: int, duration_s: float = 3600.0) -> tuple[list, dict, bytes]:
    """(scenarios, the truth of each run by run id, salt) of a hidden suite drawn from ``secret_seed``."""
    if duration_s < 1500.0:
        raise DatasetError(f"hidden runs need at least 1500 s (set-up zone and room for a fault), got {duration_s:g}")
    rng, salt = _stream(secret_seed)
    scenarios, key_runs = [], {}
    t_on = STEP1_T_ON_S
    for group in rng.permutation(GROUPS):
        candidates = [f for f in FAULTS if f.group == group and f.observable]
        fault = candidates[int(rng.integers(len(candidates)))]
        top = fault.limits[1] if fault.direction > 0 else -fault.limits[0]
        strength = round(float(rng.uniform(0.25, top)), 3)
        longest = min(1800.0, 0.25 * duration_s)
        development = 0.0 if rng.random() < 0.5 else round(float(rng.uniform(60.0, longest)), 1)
        start = round(float(rng.uniform(t_on + 300.0, duration_s - development - 300.0)), 1)
        stop = None
        if rng.random() < 0.3:
            stop = round(float(min(duration_s - 60.0, start + development + rng.uniform(300.0, 900.0))), 1)
        run_id = "H-" + "".join(rng.choice(_TOKEN_LETTERS, 8))
        event = {"fault": fault.id, "start_s": start, "strength": strength, "development_s": development,
                 "direction": fault.direction, "stop_s": stop}
        bench = {"t_on_s": t_on, "t_hor_s": duration_s}
        scenarios.append(scenario_from_dict({
            "id": run_id, "duration_s": duration_s, "sample_time_s": 1.0,
            "seed": int(rng.integers(2**31)), "noise": True, "inputs": DGEN_INPUTS, "faults": [event],
            "benchmark": bench,
        }, source=f"hidden suite [{run_id}]"))
        key_runs[run_id] = {"faults": [event], "benchmark": bench}
    return scenarios, dict(sorted(key_runs.items())), salt


def _stream(secret_seed: int):
    """The random stream of a hidden suite and its secret salt, its first 32 bytes."""
    rng = np.random.default_rng(np.random.SeedSequence([int(secret_seed), 0x5EC2E7]))
    return rng, rng.bytes(32)


def suite_salt(secret_seed: int) -> bytes:
    """The secret salt of the suite drawn from ``secret_seed`` (keyed digests of its runs are made with it)."""
    return _stream(secret_seed)[1]


def new_secret_seed() -> int:
    """128 bits from the operating system: the default secret, too large to search."""
    return secrets.randbits(128)
