"""What any method could see: each fault's signature on the benchmark's measurements, from twin runs.

Every scenario of a suite that has a fault is run twice: as it is, and without its faults (same seed, so the same
transducer noise, and the same inputs). The difference of the measured signals, faulty minus fault-free, is the
fault's signature with the noise taken out: what an ideal residual (one built on the true model) would show. It is
measured on X, F, CV - X, P1, P2 and T1 in units of the noise such a residual meets on each signal
(:func:`noise_levels`): the transducer noise sigma, and under a calibrated model with a disturbance, the whole
disturbance of the reading as the simulation replays it (a plant's residual). It is given as

* ``peak``: the largest change after the fault's onset, with its sign (the transient);
* ``low`` and ``high``: the most negative and the most positive change within the last :data:`STATIC_WINDOW_S` of
  the benchmark zone: what persists (static). They are extremes rather than a mean because the benchmark's CV is a
  sine, and many faults show only over part of its period (clogging at the top of the stroke, for example).

A scenario is *detectable* when its peak reaches :data:`DETECTABLE_SIGMA` on some signal, *marginal* between
:data:`MARGINAL_SIGMA` and that, and *undetectable* below: a single-sample test cannot then tell the fault from the
noise on the benchmark's measurements, and every such scenario lowers the ceiling of what a method can detect.
The ceiling is that of a test on one sample at a time: a method that averages over time can see a slow, lasting
change below it (more so under a disturbance whose power sits away from the change's frequencies).

Isolability: a signal's qualitative signature is ``+``, ``-`` or ``+-`` (a static change beyond
:data:`PATTERN_SIGMA` upwards, downwards or both), ``t+`` or ``t-`` (a transient beyond it that does not persist)
or ``0``. Faults whose
strongest Step I scenario gives the same pattern on every signal cannot be told apart from the measurements by
which residuals move, their sign and whether they persist; they form one group of the finest partition any method
of that kind can reach. Undetectable faults go to the fault-free diagnosis.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .._files import atomic_write_text
from .._plot import pyplot
from .._pool import DIED_STARTING, WorkerDied, run_tasks, worker_count
from .._text import jsonable, markdown_table
from ..errors import ScenarioError
from ..faults import FAULTS, get_fault
from ..faults.catalogue import ABRUPT_T_HOR_S, FAULT_FREE_DIAGNOSIS, STEP1_FAULT_START_S, STEP1_T_ON_S
from ..physics.parameters import get_model
from ..scenario import Scenario, scenario_from_dict
from ..scenario.suites import DGEN_INPUTS, run_twin

#: The measured signals a residual can be built on; CV - X is the positioner's control error.
SIGNALS = ("X", "F", "CV-X", "P1", "P2", "T1")
#: Transducer noise sigma [normalised], the same on every transducer (model-spec §4.11); CV is clean, so CV - X
#: carries the noise of X.
NOISE_SIGMA = float(get_model("dablib-1.22").noise_sigma)
#: An ideal single-sample test at 5 sigma raises a false alarm with probability 5.7e-7 per sample and signal
#: (two-sided Gaussian tail), about one per 200 hours of 1 s samples on the six signals.
DETECTABLE_SIGMA = 5.0
#: Below 3 sigma a change is within the noise's own excursions (0.27 % of the samples exceed it, about 10 per hour
#: at 1 s): a single-sample test cannot see it.
MARGINAL_SIGMA = 3.0
#: Threshold of the qualitative signature (see the module docstring).
PATTERN_SIGMA = 3.0
#: Window [s] at the end of the benchmark zone in which a persisting (static) change is sought: three periods of
#: the Step I CV sine (0.01 Hz).
STATIC_WINDOW_S = 300.0
#: Strengths tried for the smallest detectable strength, before bisection between the last two.
STRENGTH_GRID = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0)
BISECTIONS = 6


@dataclass(frozen=True)
class Signature:
    """One scenario's change on each signal [noise sigma], and its class."""

    scenario: str
    fault: str
    mode: str | None
    strength: float
    development_s: float
    peak: dict[str, float]  # signed largest change after the onset
    low: dict[str, float]  # most negative change in the last STATIC_WINDOW_S of the zone (0 if none)
    high: dict[str, float]  # most positive change there (0 if none)
    # the unit of each signal's changes [span]: the noise a residual on the true model meets (noise_levels)
    sigma: dict[str, float] = field(default_factory=lambda: dict.fromkeys(SIGNALS, NOISE_SIGMA))
    largest: float = field(init=False)
    verdict: str = field(init=False)

    def __post_init__(self):
        largest = max(abs(v) for v in self.peak.values())
        verdict = ("detectable" if largest >= DETECTABLE_SIGMA else
                   "marginal" if largest >= MARGINAL_SIGMA else "undetectable")
        object.__setattr__(self, "largest", largest)
        object.__setattr__(self, "verdict", verdict)

    def pattern(self) -> tuple[str, ...]:
        """The qualitative signature, one symbol per signal of :data:`SIGNALS`."""
        out = []
        for s in SIGNALS:
            up, down = self.high[s] >= PATTERN_SIGMA, self.low[s] <= -PATTERN_SIGMA
            if up or down:
                out.append("+-" if up and down else "+" if up else "-")
            elif abs(self.peak[s]) >= PATTERN_SIGMA:
                out.append("t+" if self.peak[s] > 0 else "t-")
            else:
                out.append("0")
        return tuple(out)


def measured(frame) -> dict[str, np.ndarray]:
    """The signals of :data:`SIGNALS` from a run's columns (normalised)."""
    cols = {name: np.asarray(frame[name], dtype=float) for name in ("CV", "X", "F", "P1", "P2", "T1")}
    return {s: cols["CV"] - cols["X"] if s == "CV-X" else cols[s] for s in SIGNALS}


def noise_levels(spec) -> dict[str, float]:
    """The noise [span, one sample's sigma] that a residual built on the true model meets on each signal of
    :data:`SIGNALS` in a run of ``spec`` (a :class:`~damadics_bench.simulate.RunSpec`): the model's transducer
    noise, and on X and F, when the model carries a calibrated disturbance of that reading, the whole disturbance
    the simulation adds to it (the transducer noise included, which the disturbance's white part tops up). CV is
    clean, so CV - X meets the noise of X. A run without noise keeps the transducer sigma as its unit."""
    sigma = float(spec.params.noise_sigma)
    levels = dict.fromkeys(SIGNALS, sigma)
    if spec.noise and spec.disturbance is not None:
        for name, d in spec.disturbance.signals.items():
            levels[name] = d.reading_rms_at(spec.sample_time_s, own_noise_rms=100.0 * sigma) / 100.0
        levels["CV-X"] = levels["X"]
    return levels


def signature(scenario: Scenario, nominal: dict[str, np.ndarray] | None = None) -> Signature:
    """The signature of the (first) fault of ``scenario`` from its twin runs; ``nominal`` is the fault-free twin's
    :func:`measured` signals when already simulated."""
    from ..simulate import run

    event = scenario.faults[0]
    spec = scenario.spec()
    sigma = noise_levels(spec)
    faulty = measured(run(spec))
    nominal = measured(run_twin(scenario)) if nominal is None else nominal
    t = np.arange(len(faulty["X"])) * scenario.sample_time_s
    t_on = scenario.benchmark.t_on_s if scenario.benchmark else 0.0
    t_hor = scenario.benchmark.t_hor_s if scenario.benchmark else scenario.duration_s
    after = (t >= max(event.start_s, t_on)) & (t < t_hor)
    end = event.stop_s if event.stop_s is not None else t_hor
    last = after & (t >= end - STATIC_WINDOW_S) & (t < end)
    peak, low, high = {}, {}, {}
    for s in SIGNALS:
        d = (faulty[s] - nominal[s]) / sigma[s]
        peak[s] = _largest(d[after])
        window = d[last] if last.any() else np.zeros(1)
        low[s], high[s] = min(0.0, float(window.min())), max(0.0, float(window.max()))
    return Signature(scenario.id, get_fault(event.fault).id, scenario.mode, float(event.strength),
                     float(event.development_s), peak, low, high, sigma)


def _largest(d: np.ndarray) -> float:
    """The value of ``d`` largest in magnitude, with its sign (0 for an empty window)."""
    return float(d[np.argmax(np.abs(d))]) if d.size else 0.0


def abrupt_scenario(fault: str, strength: float) -> Scenario:
    """An abrupt fault at the Step I operating point (DGen inputs, onset at 900 s, zone 300-1500 s)."""
    f = get_fault(fault)
    return scenario_from_dict({
        "id": f"detectability-{f.id}-{strength:.6g}", "duration_s": ABRUPT_T_HOR_S, "sample_time_s": 1.0,
        "seed": 7, "noise": True, "inputs": DGEN_INPUTS,
        "faults": [{"fault": f.id, "start_s": STEP1_FAULT_START_S, "strength": strength, "direction": f.direction}],
        "benchmark": {"t_on_s": STEP1_T_ON_S, "t_hor_s": ABRUPT_T_HOR_S},
    }, source="detectability")


def smallest_strength(fault: str) -> float | None:
    """The smallest strength [0-1] at which an abrupt ``fault`` reaches :data:`DETECTABLE_SIGMA` on some signal
    (grid, then bisection to 1/64 of the last grid step); None when even strength 1 does not."""
    nominal = measured(run_twin(abrupt_scenario(fault, 0.0)))  # the same twin for every strength

    def seen(strength: float) -> bool:
        return signature(abrupt_scenario(fault, strength), nominal).largest >= DETECTABLE_SIGMA

    prev = 0.0
    for s in STRENGTH_GRID:
        if seen(s):
            lo, hi = prev, s
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if seen(mid) else (mid, hi)
            return hi
        prev = s
    return None


def seed_variability(seeds=(7, 8)) -> dict[str, dict[str, float]]:
    """How much the fault-free actuator differs from itself between two noise seeds (same inputs), per signal,
    in noise sigma over the Step I zone: what a residual against a perfect model meets, which the twin runs take
    out."""
    a, b = (measured(run_twin(abrupt_scenario("f1", 0.0).model_copy(update={"seed": s}))) for s in seeds)
    zone = slice(round(STEP1_T_ON_S), round(ABRUPT_T_HOR_S))
    out = {}
    for s in SIGNALS:
        d = (a[s] - b[s])[zone] / NOISE_SIGMA
        out[s] = {"std": float(np.std(d)), "largest": float(np.max(np.abs(d)))}
    return out


@dataclass(frozen=True)
class Detectability:
    signatures: tuple[Signature, ...]  # one per faulty scenario, in suite order
    smallest: dict[str, float | None]  # fault -> smallest detectable abrupt strength
    groups: dict[str, tuple[str, ...]]  # the finest partition: diagnosis name -> faults (DGN0: the undetectable)
    patterns: dict[str, tuple[str, ...]]  # fault -> qualitative signature of its strongest scenario
    variability: dict[str, dict[str, float]] = field(default_factory=dict)  # seed_variability()

    def ceiling(self) -> tuple[int, int]:
        """(detectable, detectable + marginal) scenarios: the most any method can detect, without and with the
        marginal ones."""
        verdicts = [s.verdict for s in self.signatures]
        return verdicts.count("detectable"), verdicts.count("detectable") + verdicts.count("marginal")

    def indistinguishable(self) -> dict[str, list[str]]:
        """Fault -> the other faults of its group (those it cannot be told apart from)."""
        return {f: sorted(set(members) - {f}, key=lambda x: get_fault(x).number)
                for members in self.groups.values() for f in members}

    def to_dict(self) -> dict:
        lo, hi = self.ceiling()
        return {
            "kind": "damadics-detectability/1",
            "units": {"peak": "largest change after the onset [sigma: the scenario's own, per signal]",
                      "low": f"most negative change in the last {STATIC_WINDOW_S:g} s of the zone [sigma]",
                      "high": f"most positive change in the last {STATIC_WINDOW_S:g} s of the zone [sigma]",
                      "sigma": "the noise a residual on the true model meets, per signal and sample [span]: the "
                               "transducer noise, and a calibrated model's disturbance of X and F",
                      "noise_sigma": NOISE_SIGMA},
            "thresholds": {"detectable_sigma": DETECTABLE_SIGMA, "marginal_sigma": MARGINAL_SIGMA,
                           "pattern_sigma": PATTERN_SIGMA},
            "signals": list(SIGNALS),
            "scenarios": [{**asdict(s), "largest": s.largest, "verdict": s.verdict, "pattern": list(s.pattern())}
                          for s in self.signatures],
            "ceiling": {"scenarios": len(self.signatures), "detectable": lo, "with_marginal": hi},
            "smallest_detectable_strength": self.smallest,
            "patterns": {f: list(p) for f, p in self.patterns.items()},
            "groups": {name: list(members) for name, members in self.groups.items()},
            "indistinguishable": self.indistinguishable(),
            "seed_variability": self.variability,
        }


def partition(signatures) -> tuple[dict[str, tuple[str, ...]], dict[str, tuple[str, ...]]]:
    """(groups, patterns): faults grouped by the pattern of their strongest scenario (largest strength, then
    largest change); faults whose every scenario is undetectable, or that the suite lacks, go to the fault-free
    diagnosis."""
    strongest: dict[str, Signature] = {}
    for s in signatures:
        best = strongest.get(s.fault)
        if best is None or (s.strength, s.largest) > (best.strength, best.largest):
            strongest[s.fault] = s
    seen = {s.fault for s in signatures if s.verdict != "undetectable"}
    patterns = {f: strongest[f].pattern() for f in sorted(strongest, key=lambda x: get_fault(x).number)}
    by_pattern: dict[tuple, list[str]] = {}
    for f, p in patterns.items():
        if f in seen and any(sym != "0" for sym in p):
            by_pattern.setdefault(p, []).append(f)
    groups = {f"DGN{i}": tuple(members) for i, members in enumerate(by_pattern.values(), start=1)}
    grouped = {f for members in groups.values() for f in members}
    groups[FAULT_FREE_DIAGNOSIS] = tuple(f.id for f in FAULTS if f.id not in grouped)
    return groups, patterns


def _smallest_job(fault: str) -> tuple[str, float | None]:
    return fault, smallest_strength(fault)


def _call(fn, arg):
    return fn(arg)


def _run(tasks, jobs: int, progress) -> list:
    """``fn(arg)`` of every task, in order, in ``jobs`` processes of the package's pool; an interruption (Ctrl-C,
    an error) kills the workers at once (a twin pair of a day-long scenario takes a minute to finish)."""
    results: list = [None] * len(tasks)
    if jobs <= 1:
        for i, (fn, arg) in enumerate(tasks):
            results[i] = fn(arg)
            if progress:
                progress(i + 1, len(tasks))
        return results
    for done, (i, value) in enumerate(run_tasks(_call, tasks, jobs), start=1):
        if isinstance(value, WorkerDied):
            fn, arg = tasks[i]
            what = getattr(arg, "id", arg)
            raise ScenarioError(f"detectability of {what}: the worker process {value.how()}; {DIED_STARTING} (or "
                                f"analyse with jobs=1)")
        results[i] = value
        if progress:
            progress(done, len(tasks))
    return results


def analyse(scenarios, *, jobs: int | None = None, progress: Callable[[int, int], None] | None = None,
            strengths: bool = True) -> Detectability:
    """Signatures of every faulty scenario of ``scenarios``, the smallest detectable strength of every fault of
    the catalogue (``strengths``), and the partition. Work runs in ``jobs`` processes (default: one per core)."""
    faulty = [sc for sc in scenarios if sc.faults]
    if not faulty:
        raise ScenarioError("the suite holds no scenario with a fault: detectability compares each faulty run with "
                            "its fault-free twin (try step1)")
    tasks = [(signature, sc) for sc in faulty]
    if strengths:
        tasks += [(_smallest_job, f.id) for f in FAULTS]
    results = _run(tasks, worker_count(jobs, len(tasks)), progress)
    signatures = tuple(results[:len(faulty)])
    smallest = dict(results[len(faulty):])
    groups, patterns = partition(signatures)
    return Detectability(signatures, smallest, groups, patterns, seed_variability() if strengths else {})


# -- report ------------------------------------------------------------------------------------------------------

def _why(sig: Signature) -> str:
    if sig.largest == 0.0:
        return "no measured signal changes at all"
    signal = max(SIGNALS, key=lambda s: abs(sig.peak[s]))
    return f"largest change {sig.largest:.1f} sigma, on {signal}"


def _units(det: Detectability) -> str:
    """The sentence that says in which sigma the changes are given."""
    levels = {tuple(sig.sigma[x] for x in SIGNALS) for sig in det.signatures}
    transducer = {sig.sigma["P1"] for sig in det.signatures}
    if levels <= {(NOISE_SIGMA,) * len(SIGNALS)}:
        return f"in units of the transducer noise (sigma = {NOISE_SIGMA:.5f} of span)."
    if len(levels) > 1:
        return ("in units of the noise a residual on the true model meets on each signal: the transducer noise, "
                "and a calibrated model's disturbance of X and F, which differ between the scenarios (each "
                "scenario's sigma is in detectability.json).")
    (level,) = levels
    (noise,) = transducer
    own = ", ".join(f"{x} {v:.4f}" for x, v in zip(SIGNALS, level) if v != noise)
    return (f"in units of the noise a residual on the true model meets on each signal: the transducer noise "
            f"(sigma = {noise:.5f} of span) and, under the calibrated model's disturbance, {own} of span.")


def markdown(det: Detectability) -> str:
    lo, hi = det.ceiling()
    n = len(det.signatures)
    missed = [s for s in det.signatures if s.verdict != "detectable"]
    lines = [
        "# Detectability and isolability",
        "",
        f"Twin runs (the scenario with and without its fault: same seed, same inputs) give each fault's change on "
        f"the measured signals, {_units(det)} A scenario is detectable when the change reaches "
        f"{DETECTABLE_SIGMA:g} sigma, marginal from {MARGINAL_SIGMA:g} sigma (a test on one sample at a time).",
        "",
        f"**Ceiling: {lo} of {n} scenarios are detectable, {hi} with the marginal ones.** No method can detect the "
        f"others from the benchmark's measurements:",
        "",
    ]
    lines += [f"- `{s.scenario}` ({s.verdict}): {_why(s)}; {get_fault(s.fault).description}" for s in missed]
    lines += ["", "## Changes per scenario [sigma]", "",
              f"Peak: the largest change after the onset. Pattern: `+`/`-`/`+-` a change beyond {PATTERN_SIGMA:g} "
              f"sigma that persists into the last {STATIC_WINDOW_S:g} s of the zone, `t+`/`t-` one that does not, "
              f"`0` none. ![heat map](detectability.png)", ""]
    rows = [(s.scenario, s.fault, f"{s.strength:g}", *(f"{s.peak[x]:+.1f}" for x in SIGNALS), s.verdict,
             " ".join(s.pattern())) for s in det.signatures]
    lines += markdown_table(("scenario", "fault", "strength", *(f"peak {x}" for x in SIGNALS), "verdict",
                             f"pattern ({', '.join(SIGNALS)})"), rows).splitlines()
    if det.smallest:
        lines += ["", "## Smallest detectable strength", "",
                  f"An abrupt fault at the Step I operating point (onset at 900 s), the smallest strength at which "
                  f"the change reaches {DETECTABLE_SIGMA:g} sigma on some signal.", ""]
        lines += markdown_table(("fault", "description", "smallest strength"),
                                [(f, get_fault(f).description, "not detectable" if v is None else f"{v:.3g}")
                                 for f, v in det.smallest.items()]).splitlines()
    if det.variability:
        v = det.variability
        lines += ["", "## What a real residual meets", "",
                  "The twin runs share their noise, so the signatures above are free of it. A method does not have "
                  "the twin: the fault-free actuator run with two noise seeds differs by (std / largest, in sigma, "
                  "over the Step I zone) " + ", ".join(f"{s} {v[s]['std']:.1f} / {v[s]['largest']:.1f}"
                                                       for s in SIGNALS) + ". That is the transducer noise of "
                  "two runs (sqrt 2 = 1.4 sigma): the actuator itself repeats, and a residual against a perfect "
                  "model meets the transducer noise alone. Its largest excursions over 20 minutes are why a "
                  f"single-sample test needs {DETECTABLE_SIGMA:g} sigma."]
    lines += ["", "## Isolability: the finest partition", "",
              "Faults whose strongest scenario moves the same signals with the same signs, persisting or not, "
              "cannot be told apart by such a pattern; each group is an elementary diagnosis no pattern-based "
              f"method can split. `{FAULT_FREE_DIAGNOSIS}` holds the faults no method can detect (and faults the "
              "suite lacks).", ""]
    rows = [(name, ", ".join(members),
             " ".join(det.patterns[members[0]]) if members and name != FAULT_FREE_DIAGNOSIS else "–")
            for name, members in det.groups.items()]
    lines += markdown_table(("diagnosis", "faults", f"pattern ({', '.join(SIGNALS)})"), rows).splitlines()
    faults = [f.id for f in FAULTS]
    same = det.indistinguishable()
    lines += ["", "Isolability matrix: `x` where the row's fault cannot be told from the column's.", ""]
    lines += markdown_table(("", *faults), [(a, *("x" if b in same[a] else "" for b in faults))
                                            for a in faults]).splitlines()
    return "\n".join(lines) + "\n"


def heat_map(det: Detectability, path) -> None:
    """Signed peak change per scenario and signal, on a symmetric log scale [sigma]."""
    plt = pyplot()
    from matplotlib.colors import SymLogNorm

    values = np.array([[s.peak[x] for x in SIGNALS] for s in det.signatures])
    fig, ax = plt.subplots(figsize=(6.5, 0.22 * len(det.signatures) + 1.5))
    limit = max(float(np.abs(values).max()), DETECTABLE_SIGMA) if values.size else DETECTABLE_SIGMA
    image = ax.imshow(values, aspect="auto", cmap="RdBu_r",
                      norm=SymLogNorm(linthresh=MARGINAL_SIGMA, vmin=-limit, vmax=limit))
    ax.set_xticks(range(len(SIGNALS)), SIGNALS)
    ax.set_yticks(range(len(det.signatures)),
                  [f"{s.scenario}{'' if s.verdict == 'detectable' else ' (' + s.verdict + ')'}"
                   for s in det.signatures], fontsize=7)
    fig.colorbar(image, ax=ax, label="peak change [sigma of the signal's noise]")
    ax.set_title("Fault signatures: faulty minus fault-free twin")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(det: Detectability, out_dir, *, plot: bool = True) -> dict[str, Path]:
    """Write detectability.md, detectability.json and (``plot``) detectability.png into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"markdown": out_dir / "detectability.md", "json": out_dir / "detectability.json"}
    atomic_write_text(paths["json"], json.dumps(jsonable(det.to_dict()), indent=1) + "\n")
    atomic_write_text(paths["markdown"], markdown(det))
    if plot:
        paths["figure"] = out_dir / "detectability.png"
        heat_map(det, paths["figure"])
    return paths


__all__ = ["DETECTABLE_SIGMA", "MARGINAL_SIGMA", "NOISE_SIGMA", "SIGNALS", "Detectability", "Signature", "analyse",
           "noise_levels", "partition", "signature", "smallest_strength", "write_report"]
