"""The contract checks as tests of a user's own pytest suite, in the style of scikit-learn's
``parametrize_with_checks``: one test per detector and per check, that passes, fails or is skipped as the check is.

>>> from damadics_bench.evaluate.testing import parametrize_with_checks     # doctest: +SKIP
>>> @parametrize_with_checks([MyDetector(), MyDetector(threshold=0.5), "detectors/other.py"])  # doctest: +SKIP
... def test_detector_keeps_the_contract(detector, check):
...     check(detector)

A detector is given as an instance, a class (built with its default parameters), or the path of a detector file
(or the name of a registered detector), as ``damadics check`` takes it. All the checks of one detector run once, on
the first of its tests to run, and each test reports its own check. A file or name is checked as ``damadics check``
checks it, in a worker process; an instance is checked in the test's process, and is fitted in one fresh process
and run in another for the ``fresh_processes`` check (its class must then be importable by name, or defined in a
detector file). Needs pytest.
"""

from __future__ import annotations

from collections.abc import Iterable
from os import PathLike
from pathlib import Path

from ..detect.base import Detector, declared_names
from ..detect.check import CHECKS, CheckResult, check_detector, check_name
from ..errors import DetectorError
from . import channel
from .check_worker import check_in_worker, fresh_outputs, pickled_source
from .defaults import DEFAULT_CHECK_TIMEOUT_S


def parametrize_with_checks(detectors: Iterable, *, train=None, probe=None,
                            timeout_s: float | None = DEFAULT_CHECK_TIMEOUT_S):
    """A ``pytest.mark.parametrize("detector, check", ...)`` over every check of every detector of ``detectors``;
    the test calls ``check(detector)``. ``train`` (fault-free frames) and ``probe`` (a frame) replace the built-in
    data; ``timeout_s`` bounds the checks of a file, which run in a worker process."""
    import pytest

    params = []
    for item in detectors:
        detector = item() if isinstance(item, type) and issubclass(item, Detector) else item
        if not isinstance(detector, (Detector, str, PathLike)):
            raise DetectorError(f"parametrize_with_checks: {item!r} is not a detector, a detector class or the path "
                                f"of a detector file")
        checked = _Checked(detector, train, probe, timeout_s)
        for fn in CHECKS:
            name = check_name(fn)
            params.append(pytest.param(detector, _Check(name, checked), id=f"{_label(detector)}-{name}"))
    return pytest.mark.parametrize("detector, check", params)


def _label(detector) -> str:
    if isinstance(detector, Detector):
        return repr(detector) if len(repr(detector)) <= 80 else type(detector).__name__
    return Path(detector).name if str(detector).endswith(".py") else str(detector)


class _Checked:
    """The results of every check of one detector, computed on first use."""

    def __init__(self, detector, train, probe, timeout_s):
        self.detector, self.train, self.probe, self.timeout_s = detector, train, probe, timeout_s
        self._results: dict[str, CheckResult] | None = None

    def results(self) -> dict[str, CheckResult]:
        if self._results is None:
            if isinstance(self.detector, Detector):
                found = check_object(self.detector, self.train, self.probe)
            else:
                found = check_in_worker(str(self.detector), None, {}, self.train, self.probe,
                                        timeout_s=self.timeout_s).results
            self._results = {r.name: r for r in found}
        return self._results


class _Check:
    """One check of one detector, as the test calls it: ``check(detector)``."""

    def __init__(self, name: str, checked: _Checked):
        self.name, self._checked = name, checked

    def __repr__(self) -> str:
        return f"check_{self.name}"

    def __call__(self, detector) -> None:
        import pytest

        if detector is not self._checked.detector:
            raise ValueError(f"check_{self.name} was made for {self._checked.detector!r}, not {detector!r}")
        results = self._checked.results()
        result = results.get(self.name)
        if result is None:  # the worker ended early: its own result row says why
            why = next((r.message for r in results.values() if r.status == "fail"), "no result")
            pytest.fail(f"{self.name}: not run ({why})", pytrace=False)
        if result.status == "skip":
            pytest.skip(f"{self.name}: {result.message}")
        if result.status == "fail":
            pytest.fail(f"{self.name}: {result.message}", pytrace=False)


def check_object(detector: Detector, train=None, probe=None) -> list[CheckResult]:
    """Every check on a detector object, run in this process, with its fit and detect also run in fresh processes
    for the ``fresh_processes`` check (:func:`~.check_worker.fresh_outputs`)."""
    if train is None or probe is None:
        from ..scenario.check_data import probe_data

        default_train, default_probe = probe_data()
        train = default_train if train is None else train
        probe = default_probe if probe is None else probe
    try:
        source = pickled_source(detector)
    except Exception as exc:  # noqa: BLE001 - user objects that pickle refuses
        fresh = f"the detector cannot be sent to a fresh process: {type(exc).__name__}: {exc}"
    else:
        fresh = fresh_outputs(source, [channel.frame_bytes(f) for f in train], channel.frame_bytes(probe),
                              len(probe))
    if isinstance(fresh, bytes):
        try:
            fresh = channel.read_decisions(fresh, len(probe), declared_names(detector))
        except channel.ChannelError as exc:
            fresh = f"malformed decisions from the fresh process: {exc}"
    return check_detector(detector, train, probe, fresh=fresh)
