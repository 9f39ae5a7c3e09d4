"""Every run physically sound (model-spec §8.34): all outputs finite, air in the chamber, a positive absolute
pressure, and the gas law p V = m R T0 held, for every fault at every strength, and the guard that stops a run
which still leaves that range.

The grid that came before this one passed while Step I's f4 IM run held NaN. It ran 300 s with the fault from
100 s, so it saw 200 s of each fault, and its strongest case was 1.0 abrupt. Under the DABLib wiring an abrupt f4 of
0.8 or more empties the chamber about 290 s after the onset, and f4 IM reaches that strength only after about
3,800 s. So that grid was too short to see the drain, and it never ran a slow fault for long enough. The grid
below runs 1,800 s after every onset. It sweeps f4 and f8, the faults that widen the stem's dead band, finely
over 0.5-1.0. It also covers 20 hidden Step II draws, and the Step I suite at full length, on the files that
`damadics generate step1` writes (tests/dataset/test_step1_and_hidden.py, which renders the suite once).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from types import SimpleNamespace

import numpy as np
import pytest

from damadics_bench import FAULTS
from damadics_bench._pool import worker_count
from damadics_bench.simulate import run
from damadics_bench.dataset.hidden import draw_hidden
from damadics_bench.errors import SimulationError
from damadics_bench.physics.parameters import DABLIB_1_22 as P
from damadics_bench.signals import MEASUREMENT_NAMES
from damadics_bench.simulate import driver

from .helpers import DGEN_INPUTS, STEADY_INPUTS, scenario

ONSET_S = 300.0
AFTER_ONSET_S = 1800.0
STRENGTHS = (0.25, 0.5, 0.75, 0.9, 1.0)
#: CV steps across the range, every 150 s (a stepped operating point).
STEPPED_INPUTS = {**STEADY_INPUTS, "CV": {"steps": [[0, 0.5], [450, 0.1], [600, 0.9], [750, 0.3], [900, 0.97],
                                                    [1050, 0.05], [1200, 0.6], [1500, 0.2], [1800, 0.8]]}}
#: p V / (m R T0) is one product and one quotient of doubles away from 1, a few units of 2.2e-16; the DABLib
#: wiring taken literally misses by factors of 10 to 450 (model-spec §8.34), so 1e-12 leaves rounding room only.
GAS_LAW_RTOL = 1e-12


def physical_problems(frame) -> list[str]:
    """What is unphysical about one simulated run (empty when all is well)."""
    problems = []
    values = frame.drop(columns="fault_id")
    bad = ~np.isfinite(values.to_numpy())
    if bad.any():
        problems.append(f"{int(bad.sum())} non-finite values in {sorted(values.columns[bad.any(axis=0)])}")
        return problems
    mass, volume = frame["true_air_mass_kg"], frame["true_Vchamber_m3"]
    p_abs = frame["true_Ps_Pa"] + P.p_atm_pa
    if not (mass > 0).all():
        problems.append(f"air mass down to {mass.min():.3g} kg")
    if not (p_abs > 0).all() or not (p_abs <= P.p_abs_max_pa * (1 + GAS_LAW_RTOL)).all():
        problems.append(f"absolute pressure {p_abs.min():.6g}..{p_abs.max():.6g} Pa")
    gas_law = (p_abs * volume / (mass * P.gas_constant * P.air_temperature_k) - 1).abs().max()
    if not gas_law <= GAS_LAW_RTOL:
        problems.append(f"gas law off by {gas_law:.3g}")
    measured = frame[list(MEASUREMENT_NAMES)]
    if measured.min().min() < 0 or measured.max().max() > 1:
        problems.append("a measurement outside [0, 1]")
    x = frame["true_X_m"]
    if x.min() < 0 or x.max() > 1.1 * P.stroke_m:  # erosion f3 extends the travel by up to 10 %
        problems.append(f"stem displacement {x.min():.4g}..{x.max():.4g} m")
    return problems


def problems_of_run(sc) -> list[str]:
    return physical_problems(run(sc.spec()).to_pandas())


@pytest.fixture(scope="module")
def pool():
    jobs = worker_count()
    if jobs == 1:  # one core for this process (under pytest-xdist, $DAMADICS_JOBS=1): the runs are made here
        yield SimpleNamespace(map=map)
        return
    with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as executor:
        yield executor


def check_runs(pool, cases):
    """Simulate ``(label, scenario)`` pairs and assert every run is physical, listing all that are not."""
    labels, scenarios = zip(*cases)
    failures = {label: problems for label, problems in zip(labels, pool.map(problems_of_run, scenarios))
                if problems}
    assert not failures, failures


def fault_event(fault, signed, development_s=0.0):
    return {"fault": fault.id, "start_s": ONSET_S, "strength": abs(signed), "direction": 1 if signed > 0 else -1,
            "development_s": development_s}


def signed_strengths(fault, strengths=STRENGTHS):
    return [d * s for d in (1, -1) if fault.allows_direction(d) for s in strengths]


def run_of(inputs, events, noise=True):
    return scenario(inputs=inputs, faults=events, duration_s=ONSET_S + AFTER_ONSET_S, noise=noise)


@pytest.mark.slow
@pytest.mark.parametrize("fault", FAULTS, ids=lambda f: f.id)
def test_every_fault_and_strength_stays_physical(pool, fault):
    cases = [(f"{fault.id} {s:+} abrupt DGen", run_of(DGEN_INPUTS, [fault_event(fault, s)]))
             for s in signed_strengths(fault)]
    cases += [(f"{fault.id} {s:+} incipient DGen", run_of(DGEN_INPUTS, [fault_event(fault, s, AFTER_ONSET_S)]))
              for s in signed_strengths(fault, (1.0,))]
    cases += [(f"{fault.id} {s:+} abrupt {name}", run_of(inputs, [fault_event(fault, s)], noise=False))
              for s in signed_strengths(fault, (0.5, 1.0))
              for name, inputs in (("constant", STEADY_INPUTS), ("stepped", STEPPED_INPUTS))]
    check_runs(pool, cases)


@pytest.mark.slow
@pytest.mark.parametrize("fault_id", ["f4", "f8"])
def test_dead_band_faults_swept_finely(pool, fault_id):
    fault = next(f for f in FAULTS if f.id == fault_id)
    check_runs(pool, [(f"{fault_id} {s:.2f}", run_of(DGEN_INPUTS, [fault_event(fault, s)]))
                for s in np.round(np.arange(0.5, 1.0001, 0.02), 2)])


@pytest.mark.slow
def test_hidden_draws_are_physical(pool):
    # 20 fixed secret seeds, their 80 runs with a fault, all four fault groups; each run is checked in full, ground
    # truth included. What a draw decides about the physics is each fault's kind, direction, strength, development
    # and onset; a fault-free run of a draw is the DGen inputs with noise from a drawn seed, like every other
    # fault-free run, so the fault-free runs of the first draw stand for the 53 others (190 000 simulated seconds
    # fewer, 39 % of the test)
    draws = [(seed, draw_hidden(seed)[0]) for seed in range(1000, 1020)]
    cases = [(f"seed {seed} {sc.id}", sc) for seed, scenarios in draws for sc in scenarios
             if sc.faults or seed == draws[0][0]]
    assert len(cases) == 80 + sum(not sc.faults for sc in draws[0][1])
    check_runs(pool, cases)


def test_the_gas_law_check_can_fail():
    # the check above can fail: a pressure that does not belong to the air mass is caught
    frame = run(run_of(STEADY_INPUTS, [], noise=False).spec()).to_pandas()
    frame["true_Ps_Pa"] *= 1.001
    assert any("gas law" in p for p in physical_problems(frame))


def test_guard_stops_a_run_that_leaves_the_physical_range():
    # a leak gain a million times DABLib's drains the chamber faster than the positioner fills it
    leaky = P._replace(leak_gain=P.leak_gain * 1e6)
    sc = run_of(STEADY_INPUTS, [{"fault": "f9", "start_s": 100, "strength": 1.0}], noise=False)
    with pytest.raises(SimulationError) as info:
        driver.run(sc.spec().replace(params=leaky, label="scenario leaky"))
    message = str(info.value)
    assert message.startswith("scenario leaky: the simulation left the physical range at t = 100.")
    assert "f9 at strength +1" in message and "chamber air mass" in message
