"""The contract checker: small named checks that a detector keeps the plug-in contract.

Each check is a function ``check_<name>(ctx)`` that returns None when the detector passes and raises
:class:`CheckFailed` with the reason otherwise. :func:`check_detector` runs them in order and returns one
:class:`CheckResult` per check; a check whose prerequisite failed (nothing to look at when ``fit`` raises) is
reported as skipped. The checker runs the user's code in the calling process; ``damadics check`` calls it inside a
worker process of its own, with a time limit, so that a detector that exits, hangs or crashes fails a check.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import DetectorError, ScoreError
from ..signals import ALL_COLUMNS, DETECTOR_COLUMNS, TIME, TRUTH_PREFIX
from .base import DETECTED, SCORE, Detector, declared_names
from .output import check_columns, check_score, check_shape, check_types, check_values, decisions

#: Fixed fractions of the probe run at which the causality check cuts it, besides the cuts after decision changes.
CUT_FRACTIONS = (0.25, 0.5, 0.75)
#: Samples kept after a decision change when cutting there (1: the change is the last sample kept).
CUT_AFTER_CHANGE = (1, 5)
#: How many of each decision's changes the causality check cuts after.
CHANGES_CUT = 3
MAX_CUTS = 20
#: The value given to a ``random_state`` parameter left at None, for the determinism check.
FIXED_RANDOM_STATE = 0


class CheckFailed(Exception):
    """A detector fails a check; the message says why."""


class Skipped(Exception):
    """A check cannot run because an earlier one failed."""


@dataclass(frozen=True)
class CheckResult:
    name: str
    status: str  # "pass" | "fail" | "skip"
    message: str = ""

    @property
    def passed(self) -> bool:
        return self.status == "pass"


#: What user code may raise that a check reports: exceptions, and sys.exit() called inside fit or detect.
USER_ERRORS = (Exception, SystemExit)


@dataclass
class Context:
    """What the checks share: the unfitted detector, the data, and (once computed) the fitted one and its output.

    The one fit and the one detect call here serve several checks (fit returns self, the inputs are left unchanged,
    no ground truth is read), so that a slow fit is paid twice in all (the determinism check fits a second time)."""

    detector: Detector
    train: list[pd.DataFrame]
    probe: pd.DataFrame
    _fitted: Detector | None = None
    _output: object = None
    _failed: set = field(default_factory=set)
    _errors: dict = field(default_factory=dict)  # "fit" / "detect" -> the exception it raised
    _given: dict = field(default_factory=dict)  # "fit" / "detect" -> the frames it was given, after the call
    _fit_result: object = None
    _fit_clone: Detector | None = None

    def fresh_train(self) -> list[pd.DataFrame]:
        return [t.copy() for t in self.train]

    def fit_once(self) -> tuple[Detector, object]:
        """(the clone fitted, what its fit() returned); Skipped when fit() raised."""
        if "fit" in self._errors:
            raise Skipped(f"fit() raised {_describe(self._errors['fit'])}")
        if "fit" not in self._given:
            det = self.detector.clone()
            train = self.fresh_train()
            try:
                self._fit_result = det.fit(train)
            except USER_ERRORS as exc:  # user code
                self._errors["fit"] = exc
                self._failed.add("fit")
                raise Skipped(f"fit() raised {_describe(exc)}") from None
            finally:
                self._given["fit"] = train
            self._fit_clone = det
        return self._fit_clone, self._fit_result

    def fitted(self) -> Detector:
        if self._fitted is None:
            det, result = self.fit_once()
            if not isinstance(result, Detector):
                self._failed.add("fit")
                raise Skipped("fit() did not return the detector")
            self._fitted = result
        return self._fitted

    def output(self):
        if self._output is None:
            fitted = self.fitted()
            if "detect" in self._failed:
                raise Skipped("detect() failed")
            probe = self.probe.copy()
            try:
                self._output = fitted.detect(probe)
            except USER_ERRORS as exc:  # user code
                self._errors["detect"] = exc
                self._failed.add("detect")
                raise Skipped(f"detect() raised {_describe(exc)}") from None
            finally:
                self._given["detect"] = probe
        return self._output

    def valid_output(self) -> dict[str, np.ndarray]:
        try:
            return decisions(self.output(), self.probe, declared_names(self.detector))
        except DetectorError as exc:
            raise Skipped(f"the output is invalid ({exc})") from None


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _first_difference(a: dict[str, np.ndarray], b: dict[str, np.ndarray], t: np.ndarray) -> str | None:
    """Where two sets of decisions differ first, in words, or None when they are equal."""
    if list(a) != list(b):
        return f"the columns differ: {list(a)} and {list(b)}"
    for name in a:
        diff = np.flatnonzero(a[name] != b[name])
        if diff.size:
            k = int(diff[0])
            return f"{name!r} at t = {t[k]:g} s is {bool(a[name][k])} in one and {bool(b[name][k])} in the other"
    return None


# -- the checks --------------------------------------------------------------------------------------------------


def check_parameters_stored(ctx: Context) -> None:
    """__init__ stores its keyword parameters; get_params() reads them back and clone() rebuilds the detector."""
    try:
        params = ctx.detector.get_params()
        copy = ctx.detector.clone()
        again = copy.get_params()
    except DetectorError as exc:
        raise CheckFailed(str(exc)) from None
    except USER_ERRORS as exc:  # user __init__
        raise CheckFailed(f"rebuilding the detector from get_params() raised {_describe(exc)}") from None
    changed = [k for k in params if repr(params[k]) != repr(again.get(k))]
    if changed:
        raise CheckFailed(
            f"__init__ changes parameter {changed[0]!r} ({params[changed[0]]!r} becomes {again[changed[0]]!r}); "
            f"store parameters unchanged and derive values in fit()"
        )


def check_diagnoses_valid(ctx: Context) -> None:
    """The class declares its elementary diagnoses as disjoint sets of known fault ids."""
    from ..score import elementary_partition

    diagnoses = type(ctx.detector).diagnoses or {}
    for name in diagnoses:
        if not isinstance(name, str) or not name or name in (DETECTED, SCORE, TIME):
            raise CheckFailed(f"diagnosis name {name!r} is not usable as a column name")
    try:
        elementary_partition(diagnoses)
    except ScoreError as exc:
        raise CheckFailed(str(exc)) from None


def check_no_ground_truth(ctx: Context) -> None:
    """fit() and detect() work on the measured columns alone (ground truth is absent from their input)."""
    try:
        ctx.output()
    except Skipped:
        pass  # other failures are reported by the checks that follow
    for exc in ctx._errors.values():
        column = exc.args[0] if isinstance(exc, KeyError) and exc.args else None
        if isinstance(column, str) and (column in ALL_COLUMNS or column.startswith(TRUTH_PREFIX)):
            raise CheckFailed(
                f"reads the column {column!r}, which a detector never sees; its input holds only "
                f"{', '.join(DETECTOR_COLUMNS)}"
            )


def check_fit_returns_self(ctx: Context) -> None:
    """fit(runs) returns the detector itself."""
    try:
        det, result = ctx.fit_once()
    except Skipped as exc:
        raise CheckFailed(str(exc)) from None
    if result is not det:
        raise CheckFailed(f"fit() returned {type(result).__name__} {result!r:.60}, not self; end fit() with "
                          f"'return self'")


def check_detect_runs(ctx: Context) -> None:
    """detect(frame) runs on a fitted detector without raising."""
    try:
        ctx.output()
    except Skipped as exc:
        if "detect" in ctx._failed:
            raise CheckFailed(str(exc)) from None
        raise


def check_output_length_and_index(ctx: Context) -> None:
    """detect() returns a DataFrame with one row per input sample, on the input's index."""
    _as_check(check_shape, ctx.output(), ctx.probe)


def check_output_types(ctx: Context) -> None:
    """Every output column is boolean (or numeric 0/1)."""
    out = ctx.output()
    if not isinstance(out, pd.DataFrame):
        raise Skipped("the output is not a DataFrame")
    _as_check(check_types, out)


def check_decisions_binary(ctx: Context) -> None:
    """Decisions are 0/1 (True/False) with no NaN."""
    out = ctx.output()
    if not isinstance(out, pd.DataFrame):
        raise Skipped("the output is not a DataFrame")
    _as_check(check_values, out)


def check_diagnoses_declared(ctx: Context) -> None:
    """The output has 'detected', and every other column is one of the declared diagnoses."""
    out = ctx.output()
    if not isinstance(out, pd.DataFrame):
        raise Skipped("the output is not a DataFrame")
    _as_check(check_columns, out, declared_names(ctx.detector))


def check_input_unchanged(ctx: Context) -> None:
    """fit() and detect() leave the frames they are given unchanged."""
    try:
        ctx.output()
    except Skipped as exc:
        raise Skipped(f"fit/detect failed ({exc})") from None
    for label, given, kept in [("detect()", ctx._given["detect"], ctx.probe)] + [
        (f"fit() (run {i})", a, b) for i, (a, b) in enumerate(zip(ctx._given["fit"], ctx.train))
    ]:
        if not given.equals(kept):
            raise CheckFailed(f"{label} modified the frame it was given; work on a copy")


def check_deterministic(ctx: Context) -> None:
    """Two detectors with the same parameters (and a fixed random_state) fitted on the same data decide alike,
    and detect() gives the same decisions when called twice."""
    first = ctx.valid_output()
    params = ctx.detector.get_params()
    declared = declared_names(ctx.detector)
    t = ctx.probe[TIME].to_numpy()
    again = decisions(ctx.fitted().detect(ctx.probe.copy()), ctx.probe, declared)
    where = _first_difference(first, again, t)
    if where:
        raise CheckFailed(f"detect() called twice on the same run gives different decisions: {where}")
    if "random_state" in params and params["random_state"] is None:
        # an unset seed is fixed for both fits, as a user would fix it to compare two runs
        params["random_state"] = FIXED_RANDOM_STATE
        runs = [decisions(type(ctx.detector)(**params).fit(ctx.fresh_train()).detect(ctx.probe.copy()),
                          ctx.probe, declared) for _ in range(2)]
    else:
        runs = [first, decisions(type(ctx.detector)(**params).fit(ctx.fresh_train()).detect(ctx.probe.copy()),
                                 ctx.probe, declared)]
    where = _first_difference(runs[0], runs[1], t)
    if where:
        raise CheckFailed(f"two fits with the same parameters give different decisions: {where}")


def check_causal(ctx: Context) -> None:
    """Decisions up to time t do not change when the data after t is cut off (several cut points)."""
    full = ctx.valid_output()
    fitted = ctx.fitted()
    t = ctx.probe[TIME].to_numpy()
    declared = declared_names(ctx.detector)
    for k in cut_points(full, len(ctx.probe)):
        part = ctx.probe.iloc[:k].copy()
        try:
            got = decisions(fitted.detect(part), part, declared)
        except USER_ERRORS as exc:  # user code
            raise CheckFailed(f"detect() on the run cut after t = {t[k - 1]:g} s fails: {_describe(exc)}") from None
        for name, values in got.items():
            diff = np.flatnonzero(values != full[name][:k])
            if diff.size:
                j = int(diff[0])
                raise CheckFailed(
                    f"looks ahead: {name!r} at t = {t[j]:g} s is {bool(full[name][j])} on the whole run but "
                    f"{bool(values[j])} when the data after t = {t[k - 1]:g} s is removed"
                )


def cut_points(full: dict[str, np.ndarray], n: int) -> list[int]:
    """Prefix lengths to cut at: fixed fractions of the run, and just after changes of each decision."""
    cuts = {int(n * f) for f in CUT_FRACTIONS}
    for values in full.values():
        changes = np.flatnonzero(values[1:] != values[:-1]) + 1
        if changes.size:
            # The first, the middle and the last change: spread over the run, not bunched at its start.
            for c in changes[np.unique(np.linspace(0, changes.size - 1, CHANGES_CUT).round().astype(int))]:
                cuts.update(int(c) + after for after in CUT_AFTER_CHANGE)
    return sorted(c for c in cuts if 2 <= c < n)[:MAX_CUTS]


def check_picklable(ctx: Context) -> None:
    """The fitted detector survives pickling (the evaluation sends it to worker processes) and decides alike."""
    fitted = ctx.fitted()
    full = ctx.valid_output()
    try:
        copy = pickle.loads(pickle.dumps(fitted))
    except USER_ERRORS as exc:  # user objects
        raise CheckFailed(f"the fitted detector cannot be pickled: {_describe(exc)}") from None
    got = decisions(copy.detect(ctx.probe.copy()), ctx.probe, declared_names(ctx.detector))
    where = _first_difference(full, got, ctx.probe[TIME].to_numpy())
    if where:
        raise CheckFailed(f"the unpickled detector decides differently: {where}")


#: Relative tolerance between a score on the whole probe run and on a cut one: summation order inside BLAS kernels
#: may change with the number of rows and move the last bits (about 1e-16 relative); reading ahead moves a score by
#: far more than 1e-9.
SCORE_RTOL = 1e-9


def check_score_values(ctx: Context) -> None:
    """The optional 'score' column is a float, finite at every sample (on the input's index, as every column)."""
    out = ctx.output()
    if not isinstance(out, pd.DataFrame):
        raise Skipped("the output is not a DataFrame")
    _as_check(check_score, out)


def check_score_causal(ctx: Context) -> None:
    """The score up to time t does not change when the data after t is cut off (a quarter, half and three quarters
    into the probe run, and just after the first alarm)."""
    out = ctx.output()
    if not isinstance(out, pd.DataFrame) or SCORE not in out.columns:
        return
    full_decisions = ctx.valid_output()
    try:
        full = check_score(out)
    except DetectorError as exc:
        raise Skipped(f"the score is invalid ({exc})") from None
    fitted = ctx.fitted()
    t = ctx.probe[TIME].to_numpy()
    n = len(ctx.probe)
    cuts = {int(n * f) for f in CUT_FRACTIONS}
    rises = np.flatnonzero(full_decisions[DETECTED][1:] & ~full_decisions[DETECTED][:-1]) + 1
    cuts.update(int(k) + 1 for k in rises[:1])
    for k in sorted(c for c in cuts if 2 <= c < n):
        part = ctx.probe.iloc[:k].copy()
        try:
            got = check_score(fitted.detect(part))
        except Exception as exc:  # noqa: BLE001 - user code
            raise CheckFailed(f"detect() on the run cut after t = {t[k - 1]:g} s fails: {_describe(exc)}") from None
        if got is None:
            raise CheckFailed(f"detect() returns no {SCORE!r} on the run cut after t = {t[k - 1]:g} s")
        scale = float(np.max(np.abs(full[:k]))) if k else 0.0
        diff = np.flatnonzero(np.abs(got - full[:k]) > SCORE_RTOL * max(scale, np.finfo(float).tiny))
        if diff.size:
            j = int(diff[0])
            raise CheckFailed(
                f"looks ahead: {SCORE!r} at t = {t[j]:g} s is {full[j]:.9g} on the whole run but {got[j]:.9g} when "
                f"the data after t = {t[k - 1]:g} s is removed"
            )


def _as_check(fn, *args) -> None:
    try:
        fn(*args)
    except DetectorError as exc:
        raise CheckFailed(str(exc)) from None


CHECKS: tuple[Callable[[Context], None], ...] = (
    check_parameters_stored,
    check_diagnoses_valid,
    check_fit_returns_self,
    check_detect_runs,
    check_no_ground_truth,
    check_output_length_and_index,
    check_output_types,
    check_decisions_binary,
    check_diagnoses_declared,
    check_input_unchanged,
    check_deterministic,
    check_causal,
    check_picklable,
    check_score_values,
    check_score_causal,
)


def check_name(fn) -> str:
    return fn.__name__.removeprefix("check_")


def check_detector(detector: Detector, train: list[pd.DataFrame] | None = None,
                   probe: pd.DataFrame | None = None, *,
                   on_result: Callable[[CheckResult], None] | None = None) -> list[CheckResult]:
    """Run every check on ``detector`` (unfitted); default data: :func:`~damadics_bench.scenario.check_data.probe_data`.
    ``on_result`` is called with each result as soon as it is known."""
    if train is None or probe is None:
        from ..scenario.check_data import probe_data

        default_train, default_probe = probe_data()
        train = default_train if train is None else train
        probe = default_probe if probe is None else probe
    columns = list(DETECTOR_COLUMNS)
    ctx = Context(detector, [t[columns].reset_index(drop=True) for t in train], probe[columns].reset_index(drop=True))
    results = []
    for fn in CHECKS:
        try:
            fn(ctx)
        except CheckFailed as exc:
            results.append(CheckResult(check_name(fn), "fail", str(exc)))
        except Skipped as exc:
            results.append(CheckResult(check_name(fn), "skip", f"skipped: {exc}"))
        except USER_ERRORS as exc:  # user code failing inside a check
            results.append(CheckResult(check_name(fn), "fail", f"raised {_describe(exc)}"))
        else:
            results.append(CheckResult(check_name(fn), "pass"))
        if on_result is not None:
            on_result(results[-1])
    return results
