"""How fast a hidden dataset's secret seed is found from its public run ids: the search an attacker would run.

The run ids of a hidden suite (``H-xxxxxxxx``, in ``index.json``) come from the same random stream as the faults.
Replaying the stream of each candidate seed up to the first run id, with numpy alone, tells a candidate apart;
this script replays it for a block of seeds, checks that it finds a known small seed, and prints the search rate
(seeds per second on one core) and what that rate means for seeds below 2**32, 2**48 and 2**64. The threshold of
``damadics_bench.dataset.hidden.GUESSABLE_BELOW`` rests on this figure.

Usage: ``python benchmarks/secret_seed_search.py [SEEDS]`` (default 20000 seeds)
"""

from __future__ import annotations

import sys
import time

import numpy as np

from damadics_bench.dataset.hidden import draw_hidden
from damadics_bench.faults.catalogue import GROUPS
from damadics_bench.scenario.hidden_suite import FAULT_FREE_RUNS, HIDDEN_SUITE_VERSION, _TOKEN_LETTERS


def first_run_id(seed: int, duration_s: float = 3600.0) -> str:
    """The first run id the hidden suite of ``seed`` draws (the order of draws of ``draw_hidden_suite``: the salt,
    the number of fault-free runs, the order of the runs, then the first run's name)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5EC2E7, HIDDEN_SUITE_VERSION]))
    rng.bytes(32)
    fault_free = int(rng.integers(FAULT_FREE_RUNS[0], FAULT_FREE_RUNS[1] + 1))
    rng.permutation(len(GROUPS) + fault_free)
    return "H-" + "".join(rng.choice(_TOKEN_LETTERS, 8))


def main(n: int) -> None:
    secret = n // 2
    public = {sc.id for sc in draw_hidden(secret, 3600.0)[0]}
    t0 = time.perf_counter()
    found = [s for s in range(n) if first_run_id(s) in public]
    elapsed = time.perf_counter() - t0
    assert secret in found, "the replay no longer follows draw_hidden_suite"
    rate = n / elapsed
    print(f"searched {n} seeds in {elapsed:.2f} s: {rate:,.0f} seeds/s on one core; found {found}")
    for bits in (20, 32, 48, 64):
        seconds = 2**bits / rate
        print(f"  all seeds below 2**{bits}: {seconds:,.3g} core-s = {seconds / 3.156e7:,.3g} core-years")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)
