"""The contract checker: small named checks that a detector keeps the plug-in contract.

Each check is a function ``check_<name>(ctx)`` that returns None when the detector passes and raises
:class:`CheckFailed` with the reason otherwise. :func:`check_detector` runs them in order and returns one
:class:`CheckResult` per check; a check whose prerequisite failed (nothing to look at when ``fit`` raises) is
reported as skipped. The checker runs the user's code in the calling process; ``damadics check`` calls it inside a
worker process of its own, with a time limit, so that a detector that exits, hangs or crashes fails a check, and
before that fits the detector in one fresh process and runs it in another, as the evaluation does: what that gives
is ``fresh``, compared by :func:`check_fresh_processes` with what the checker's own fit gives.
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
from .causality import CUT_AFTER_CHANGE, cut_points, describe_change, first_change, looks_ahead
from .output import check_columns, check_score, check_shape, check_types, check_values, decisions

#: Most cuts of the probe run, and of the long probe run, in the causality checks (see :mod:`.causality`).
MAX_CUTS, LONG_CUTS = 20, 4
#: The value given to a ``random_state`` parameter left at None, for the determinism check.
FIXED_RANDOM_STATE = 0
#: Why the fresh-process check is skipped when the caller has not run the detector in fresh processes.
NO_FRESH = ("needs the detector fitted in one fresh process and run in another (damadics check, "
            "damadics_bench.evaluate.check_in_worker or damadics_bench.evaluate.testing.parametrize_with_checks do it)")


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
    long: pd.DataFrame | None = None  # the long probe run, cut again by the causality checks
    fresh: object = None  # the outputs on ``probe`` fitted and run in fresh processes (a dict), why not (a str), or None
    _fitted: Detector | None = None
    _output: object = None
    _failed: set = field(default_factory=set)
    _errors: dict = field(default_factory=dict)  # "fit" / "detect" -> the exception it raised
    _given: dict = field(default_factory=dict)  # "fit" / "detect" -> the frames it was given, after the call
    _fit_result: object = None
    _fit_clone: Detector | None = None
    _runs: dict = field(default_factory=dict)  # ("probe" | "long", k) -> what detect() returned on the first k samples

    def frame(self, which: str) -> pd.DataFrame:
        return self.probe if which == "probe" else self.long

    def run(self, which: str, k: int | None = None):
        """What the fitted detector returns on the first ``k`` samples (all: None) of the probe or long probe run,
        computed once; the exception when it raised."""
        frame = self.frame(which)
        k = len(frame) if k is None else k
        if which == "probe" and k == len(frame):
            return self.output()
        if (which, k) not in self._runs:
            fitted = self.fitted()
            try:
                self._runs[which, k] = fitted.detect(frame.iloc[:k].copy())
            except USER_ERRORS as exc:  # user code
                self._runs[which, k] = exc
        return self._runs[which, k]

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
    found = first_change(a, b)
    if found is None:
        return None
    name, k = found
    return describe_change(name, k, a, b, t, "in one", "in the other")


# -- the checks --------------------------------------------------------------------------------------------------


def check_parameters_stored(ctx: Context) -> None:
    """__init__ stores its keyword parameters; get_params() reads them back and clone() rebuilds the detector."""
    try:
        params = ctx.detector.get_params(deep=False)
        copy = ctx.detector.clone()
        again = copy.get_params(deep=False)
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
    params = ctx.detector.get_params(deep=False)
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
    """Decisions up to time t do not change when the data after t is cut off: the probe run cut at up to
    :data:`MAX_CUTS` points, the long probe run at up to :data:`LONG_CUTS` (just after decision changes, at fixed
    fractions of the run and late in it)."""
    _causality(ctx, ctx.valid_output(), decisions_only=True)


def _causality(ctx: Context, full: dict[str, np.ndarray], *, decisions_only: bool) -> None:
    """CheckFailed at the first cut of the probe run, then of the long probe run, whose output departs from the
    whole run's (decisions, or the score)."""
    declared = declared_names(ctx.detector)
    what = "decisions" if decisions_only else SCORE
    runs = [("probe", full, MAX_CUTS, CUT_AFTER_CHANGE)]
    if ctx.long is not None:
        runs.append(("long", None, LONG_CUTS, (1,)))
    for which, whole, most, after in runs:
        frame = ctx.frame(which)
        where = "" if which == "probe" else f" on the long probe run ({len(frame)} samples)"
        t = frame[TIME].to_numpy()
        if whole is None:  # the decisions place the cuts, for the score too (the same detect() calls serve both)
            label = f"{where.strip()}, the whole run"
            whole = _valid(ctx.run(which), frame, declared, True, label)
            if not decisions_only:
                whole.update(_valid(ctx.run(which), frame, declared, False, label))
                if SCORE not in whole:
                    raise CheckFailed(f"detect() returns no {SCORE!r}{where}")
        decided = {n: v for n, v in whole.items() if n != SCORE}
        for k in cut_points(len(frame), decided, most=most, after_change=after):
            got = _valid(ctx.run(which, k), frame.iloc[:k], declared, decisions_only,
                         f"{where.strip()} cut after t = {t[k - 1]:g} s".strip())
            reason = looks_ahead(whole, got, k, t, names=[n for n in whole if (n == SCORE) != decisions_only])
            if reason:
                raise CheckFailed(reason.replace("looks ahead:", f"looks ahead{where}:", 1))


def _valid(out, frame: pd.DataFrame, declared, decisions_only: bool, where: str) -> dict[str, np.ndarray]:
    """The checked decisions (or score) of one output; CheckFailed naming ``where`` when detect() raised or the
    output is invalid."""
    if isinstance(out, BaseException):
        raise CheckFailed(f"detect() on the run {where} fails: {_describe(out)}")
    try:
        if decisions_only:
            return decisions(out, frame, declared)
        check_shape(out, frame)
        score = check_score(out)
        return {} if score is None else {SCORE: score}
    except DetectorError as exc:
        raise CheckFailed(f"detect() on the run {where}: {exc}") from None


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


#: Why the score checks are skipped for a detector that gives decisions alone: there is nothing of the score to check.
NO_SCORE = "the output has no 'score' column (the score is optional)"


def _score_or_skip(ctx: Context, out: pd.DataFrame) -> None:
    """Skipped when the detector gives no score; CheckFailed when it gives one on the long probe run but not on the
    probe run (a score on some calls only: the probe's score checks would check nothing)."""
    if SCORE in out.columns:
        return
    if ctx.long is not None:
        long = ctx.run("long")
        if isinstance(long, pd.DataFrame) and SCORE in long.columns:
            raise CheckFailed(f"detect() returns a {SCORE!r} column on the long probe run ({len(ctx.long)} samples) "
                              f"but not on the probe run ({len(ctx.probe)} samples); give it on every call or on none")
    raise Skipped(NO_SCORE)


def check_score_values(ctx: Context) -> None:
    """The optional 'score' column is a float, finite at every sample (on the input's index, as every column)."""
    out = ctx.output()
    if not isinstance(out, pd.DataFrame):
        raise Skipped("the output is not a DataFrame")
    _score_or_skip(ctx, out)
    _as_check(check_score, out)


def check_score_causal(ctx: Context) -> None:
    """The score up to time t does not change when the data after t is cut off (the cuts of :func:`check_causal`;
    scores compared to :data:`~damadics_bench.detect.causality.SCORE_RTOL`)."""
    out = ctx.output()
    if not isinstance(out, pd.DataFrame):
        raise Skipped("the output is not a DataFrame")
    try:
        _score_or_skip(ctx, out)
    except CheckFailed:  # said once, by score_values
        raise Skipped("the score is given on some calls only (see score_values)") from None
    full_decisions = ctx.valid_output()
    try:
        full = check_score(out)
    except DetectorError as exc:
        raise Skipped(f"the score is invalid ({exc})") from None
    # cut where the decisions change, as check_causal does (the same detect() calls serve both checks)
    _causality(ctx, {**full_decisions, SCORE: full}, decisions_only=False)


def check_fresh_processes(ctx: Context) -> None:
    """Fitted in one fresh process and run in another, as the evaluation runs it, the detector decides as when it
    is fitted and run in one process: its fitted state lives in the instance, not in a module global or a class
    attribute (which a fresh process does not have)."""
    local = ctx.valid_output()
    if ctx.fresh is None:
        raise Skipped(NO_FRESH)
    if isinstance(ctx.fresh, str):
        try:
            pickle.dumps(ctx.fitted())
        except USER_ERRORS:  # user objects: the picklable check has said so
            raise Skipped("the fitted detector cannot be pickled (see picklable)") from None
        raise CheckFailed(f"fitted in one fresh process and run in another, as the evaluation runs it: {ctx.fresh}")
    out = ctx.output()
    try:
        score = check_score(out)
    except DetectorError:
        score = None
    here = {**local, **({SCORE: score} if score is not None else {})}
    found = first_change(here, ctx.fresh)
    if found is None and list(ctx.fresh) != list(here):
        found = next(n for n in ctx.fresh if n not in here), 0
    if found is not None:
        name, j = found
        t = ctx.probe[TIME].to_numpy()
        raise CheckFailed(
            "decides otherwise when fitted in one fresh process and run in another, as the evaluation runs it: "
            + describe_change(name, j, here, ctx.fresh, t, "when fitted and run in one process",
                              "when fitted and run in fresh processes")
            + "; keep what fit() learns on the instance (self.name_ = ...), not in a module global or a class "
              "attribute")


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
    check_fresh_processes,
    check_score_values,
    check_score_causal,
)


def check_name(fn) -> str:
    return fn.__name__.removeprefix("check_")


def check_detector(detector: Detector, train: list[pd.DataFrame] | None = None,
                   probe: pd.DataFrame | None = None, *,
                   on_result: Callable[[CheckResult], None] | None = None, long: pd.DataFrame | None = None,
                   fresh: dict[str, np.ndarray] | str | None = None) -> list[CheckResult]:
    """Run every check on ``detector`` (unfitted); default data: :func:`~damadics_bench.scenario.check_data.probe_data`
    and, for the causality checks, :func:`~damadics_bench.scenario.check_data.long_probe`. ``on_result`` is called
    with each result as soon as it is known. ``fresh`` is what the detector fitted in one fresh process and run in
    another returned on ``probe`` (decisions and score as arrays; :func:`damadics_bench.evaluate.check_worker.fresh_outputs`
    makes it), or why that failed; without it, the fresh-process check is skipped."""
    from ..scenario import check_data

    if train is None or probe is None:
        default_train, default_probe = check_data.probe_data()
        train = default_train if train is None else train
        probe = default_probe if probe is None else probe
    long = check_data.long_probe() if long is None else long
    columns = list(DETECTOR_COLUMNS)
    ctx = Context(detector, [t[columns].reset_index(drop=True) for t in train], probe[columns].reset_index(drop=True),
                  long=long[columns].reset_index(drop=True), fresh=fresh)
    results = []
    for fn in CHECKS:
        try:
            fn(ctx)
        except CheckFailed as exc:
            results.append(CheckResult(check_name(fn), "fail", str(exc)))
        except Skipped as exc:
            results.append(CheckResult(check_name(fn), "skip", str(exc)))  # SKIP says it
        except USER_ERRORS as exc:  # user code failing inside a check
            results.append(CheckResult(check_name(fn), "fail", f"raised {_describe(exc)}"))
        else:
            results.append(CheckResult(check_name(fn), "pass"))
        if on_result is not None:
            on_result(results[-1])
    return results
