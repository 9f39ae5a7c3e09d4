"""The truth of a run: its fault events and its benchmark zone, in one model.

A scenario's faults and zone, the resolved scenario a run file carries, a hidden dataset's key and the scorer all
speak of it through :class:`RunTruth`. Its fault events are :class:`~damadics_bench.scenario.schema.FaultEvent`
(the scenario's own model, with every check of a scenario), and its validator holds the rule that a run file can
label: one active fault at a time (:func:`~damadics_bench.score.events.first_overlap`).
"""

from __future__ import annotations

import math
from typing import Any, Optional

from pydantic import BaseModel, ConfigDict, ValidationError, field_validator, model_validator

from .._validation import fail, format_errors, number
from ..errors import DatasetError
from ..score.events import first_overlap
from .schema import Benchmark, FaultEvent

__all__ = ["Benchmark", "FaultEvent", "RunTruth", "run_truth", "truth_of", "zone_of"]


class RunTruth(BaseModel):
    """A run's fault events (as given; :attr:`events` in time order) and benchmark zone (None: the whole run).

    Other keys of the mapping it is read from (the rest of a resolved scenario) are ignored.
    """

    model_config = ConfigDict(extra="ignore", frozen=True)

    faults: tuple[FaultEvent, ...] = ()
    benchmark: Optional[Benchmark] = None

    @field_validator("faults", mode="before")
    @classmethod
    def _complete(cls, value: Any) -> Any:
        """None is no fault; an event read from a file (a mapping) must state every field: the files are written
        with all of them, so a missing one is damage, not a default."""
        if value is None:
            return ()
        if isinstance(value, (list, tuple)):
            for i, ev in enumerate(value):
                if isinstance(ev, dict):
                    missing = [name for name in FaultEvent.model_fields if name not in ev]
                    if missing:
                        raise fail("is required", i, missing[0])
        return value

    @model_validator(mode="after")
    def _one_at_a_time(self):
        spans = [(ev.start_s, ev.stop_s) for ev in self.faults]
        pair = first_overlap(spans)
        if pair is not None:
            i, j = pair
            a, b = self.faults[i], self.faults[j]
            until = "never stopped" if a.stop_s is None else f"{number(a.start_s)} s to {number(a.stop_s)} s"
            raise fail(f"faults[{i}] ({a.fault}, {until}) and faults[{j}] ({b.fault}, from {number(b.start_s)} s) "
                       f"are active at the same time; a run file labels one active fault per sample (fault_id), so "
                       f"give faults[{i}] a stop_s at or before {number(b.start_s)} s, or start faults[{j}] later")
        return self

    @model_validator(mode="after")
    def _inside_the_zone(self):
        """Every fault starts inside the benchmark zone: the scores count a fault from its onset in the zone, and the
        zone's time without a fault started in it as fault-free, so a fault active from before the zone would
        turn its detection into false alarms, and one after the zone is never scored."""
        if self.benchmark is None:
            return self
        t_on, t_hor = self.benchmark.t_on_s, self.benchmark.t_hor_s
        for i, ev in enumerate(self.faults):
            if not t_on <= ev.start_s < t_hor:
                raise fail(f"must lie in the benchmark zone [t_on_s, t_hor_s) = [{number(t_on)}, {number(t_hor)}) s, "
                           f"where the fault is scored, got {number(ev.start_s)}; start the fault inside the zone, "
                           f"or move the zone (benchmark.t_on_s, t_hor_s) to hold it", "faults", i, "start_s")
        return self

    @property
    def events(self) -> tuple[FaultEvent, ...]:
        """The fault events in time order."""
        return tuple(sorted(self.faults, key=lambda ev: ev.start_s))

    @property
    def fault(self) -> str | None:
        """The id of the first fault, None for a fault-free run."""
        events = self.events
        return events[0].fault if events else None

    @property
    def t_on_s(self) -> float | None:
        return self.benchmark.t_on_s if self.benchmark is not None else None

    @property
    def t_hor_s(self) -> float | None:
        return self.benchmark.t_hor_s if self.benchmark is not None else None


def run_truth(doc: Any, where: str, what: str = "run") -> RunTruth:
    """``doc`` (a mapping with ``faults`` and ``benchmark``, or a :class:`RunTruth`) checked as a run's truth;
    a :class:`~damadics_bench.errors.DatasetError` names ``where`` and the field."""
    if isinstance(doc, RunTruth):
        return doc
    try:
        return RunTruth.model_validate(doc)
    except ValidationError as exc:
        raise DatasetError(format_errors(exc, where, RunTruth, what=what)) from None


def truth_of(scenario) -> RunTruth:
    """The truth of a :class:`~damadics_bench.scenario.schema.Scenario` (its faults and zone); a
    :class:`~damadics_bench.errors.DatasetError` when a run file could not label it (two faults at once)."""
    return run_truth({"faults": scenario.faults, "benchmark": scenario.benchmark}, scenario.source, what="scenario")


def zone_of(t_on_s, t_hor_s) -> Benchmark | None:
    """A benchmark zone from two times (None unless both are finite numbers)."""
    if t_on_s is None or t_hor_s is None or not (math.isfinite(t_on_s) and math.isfinite(t_hor_s)):
        return None
    return Benchmark(t_on_s=float(t_on_s), t_hor_s=float(t_hor_s))
