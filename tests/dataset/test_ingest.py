"""Measured records as datasets: the detector's columns in span units, a fault-free truth or a fault log's."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from damadics_bench.dataset.ingest import ingest, read_fault_log
from damadics_bench.dataset.load import load_dataset, read_frame, read_scoring_inputs
from damadics_bench.errors import DatasetError, InputDataError


@dataclass
class _Rec:
    source: str = "17112001.txt"
    map_id: str = "lublin-daily-actuator3"
    sample_time_s: float = 1.0
    t_offset_s: float = 57000.0
    t: np.ndarray = field(default_factory=lambda: np.arange(1200, dtype=float))
    inputs: dict = field(default_factory=lambda: {"CV": np.full(1200, 0.6), "P1": np.full(1200, 3.5e6),
                                                  "P2": np.full(1200, 2.6e6), "T1": np.full(1200, 100.0)})
    outputs: dict = field(default_factory=lambda: {"X": np.full(1200, 0.55), "F": np.full(1200, 0.4)})


LOG = """item,date_ddmmyyyy,date_iso,actuator,fault,start_s,end_s,note
17,17112001,2001-11-17,3,f16,57475,57530,
18,17112001,2001-11-17,3,f16,57675,57800,
19,17112001,2001-11-17,3,f19,58150,58325,
20,17112001,2001-11-17,2,f17,57100,57200,another actuator
21,09112001,2001-11-09,3,f16,57100,57200,another day
"""


def test_a_record_without_a_log_is_a_fault_free_dataset_in_span_units(tmp_path):
    done = ingest(_Rec(), tmp_path / "real", run_id="lublin-a3")
    data = load_dataset(done.directory)
    (run,) = data.runs
    assert run.run_id == "lublin-a3" and run.truth.faults == () and run.rows == 1200
    frame = read_frame(run)
    assert frame["P1"].iloc[0] == pytest.approx(3.5e6 / 4.0e6) and frame["T1"].iloc[0] == pytest.approx(0.5)
    assert frame["CV"].iloc[0] == 0.6 and frame["X"].iloc[0] == 0.55
    t, fs = read_scoring_inputs(run)
    assert np.all(fs == 0) and t[-1] == 1199.0


def test_a_fault_log_gives_the_events_of_the_record_s_day_actuator_and_range(tmp_path):
    log = tmp_path / "faults.csv"
    log.write_text(LOG)
    done = ingest(_Rec(), tmp_path / "step3", run_id="a3-17112001", fault_log=log, date="2001-11-17", actuator=3)
    # the record covers 57000-58200 s of the day: both f16 events and the start of the f19 one
    assert [(e["fault"], e["start_s"], e["stop_s"]) for e in done.faults] == [
        ("f16", 475.0, 530.0), ("f16", 675.0, 800.0), ("f19", 1150.0, 1200.0)]
    (run,) = load_dataset(done.directory).runs
    assert run.fault == "f16" and len(run.truth.faults) == 3
    t, fs = read_scoring_inputs(run)
    active = fs != 0
    # an event is active on (start_s, stop_s), as FGen makes it: 54 + 124 + 49 samples
    assert active.sum() == 54 + 124 + 49
    assert np.all(active[(t > 475) & (t < 530)]) and not active[(t >= 530) & (t <= 675)].any()
    frame = load_dataset(done.directory).runs[0]
    import pyarrow.parquet as pq
    ids = pq.read_table(frame.path).column("fault_id").to_numpy()
    assert np.array_equal(ids != 0, active) and set(ids[active]) == {16, 19}


def test_bad_logs_and_records_are_one_message(tmp_path):
    log = tmp_path / "bad.csv"
    log.write_text("date_iso,actuator,fault,start_s,end_s\n2001-11-17,3,f42,10,20\n")
    with pytest.raises(InputDataError, match=r"bad.csv row 1.*fault"):
        read_fault_log(log)
    log.write_text("date_iso,actuator,fault,start_s,end_s\n2001-11-17,3,f16,30,20\n")
    with pytest.raises(InputDataError, match="end_s must be after start_s"):
        read_fault_log(log)
    log.write_text("actuator,fault,start_s\n3,f16,30\n")
    with pytest.raises(InputDataError, match="end_s"):
        read_fault_log(log)
    with pytest.raises(InputDataError, match="--date"):
        ingest(_Rec(), tmp_path / "x", run_id="r", fault_log=log)
    rec = _Rec()
    rec.outputs["F"] = rec.outputs["F"].copy()
    rec.outputs["F"][100:110] = np.nan
    with pytest.raises(InputDataError, match=r"F is missing at 10 sample\(s\), the first at 57100 s"):
        ingest(rec, tmp_path / "gap", run_id="r")
    ingest(_Rec(), tmp_path / "once", run_id="r")
    with pytest.raises(DatasetError, match="not an empty folder"):
        ingest(_Rec(), tmp_path / "once", run_id="r")


def _moving_record(n, t_offset_s, drop=()):
    """A record whose stem follows CV, except where ``drop`` ((start, stop) in file seconds) holds it 0.2 lower."""
    rng = np.random.default_rng(1)
    cv = np.clip(0.6 + 0.05 * np.cumsum(rng.standard_normal(n)) / np.sqrt(n), 0.3, 0.9)
    x = cv + 0.002 * rng.standard_normal(n)
    t = np.arange(n, dtype=float)
    for start, stop in drop:
        x[(t + t_offset_s > start) & (t + t_offset_s < stop)] -= 0.2
    return _Rec(t=t, t_offset_s=t_offset_s, inputs={"CV": cv, "P1": np.full(n, 3.5e6), "P2": np.full(n, 2.6e6),
                                                     "T1": np.full(n, 100.0)},
                outputs={"X": x, "F": np.full(n, 0.4)})


def test_an_ingested_record_plots_its_logged_faults_without_a_twin(tmp_path):
    from damadics_bench.dataset.figures import run_figure

    log = tmp_path / "faults.csv"
    log.write_text(LOG)
    done = ingest(_Rec(), tmp_path / "step3", run_id="a3", fault_log=log, date="2001-11-17", actuator=3)
    (run,) = load_dataset(done.directory).runs
    fig, notes = run_figure(run.path)
    # loop, flow, pressures and the fault strength; no residual panel, since nothing simulates a measured record
    assert [ax.get_ylabel() for ax in fig.axes][3] == "fault strength" and len(fig.axes) == 4
    assert notes == ["no residual panel: a measured record has no simulated fault-free twin"]


@pytest.mark.slow  # starts worker processes
def test_step3_a_detector_is_scored_against_the_fault_log(tmp_path):
    """Trained on a fault-free record, evaluated on a record of a day whose log holds a fault where the stem lags."""
    from damadics_bench.evaluate import evaluate

    from ..conftest import REPO

    log = tmp_path / "faults.csv"
    log.write_text(LOG)
    train = ingest(_moving_record(1800, 0.0), tmp_path / "train", run_id="fault-free").directory
    # the record's 57000-58200 s hold both f16 events of actuator 3 and the start of its f19 one; the stem lags
    # during the first f16 event only
    data = ingest(_moving_record(1200, 57000.0, drop=[(57475, 57530)]), tmp_path / "step3", run_id="a3",
                  fault_log=log, date="2001-11-17", actuator=3).directory
    results = evaluate(str(REPO / "baselines" / "residual_threshold.py"), data, train, jobs=1, probe_runs=0)
    (row,) = results.runs
    assert row["status"] == "ok" and row["fault"] == "f16"
    # the benchmark indexes score the first event (475-530 s on the run's axis): detected inside it (t_dt is the
    # delay from its onset)
    assert row["t_dt"] is not None and 0.0 <= row["t_dt"] < 55.0
    # event-wise: three logged episodes, one of them detected, and no alarm raised between them
    assert (row["episodes"], row["episodes_detected"], row["false_alarm_episodes"]) == (3, 1, 0)


def test_a_reading_beyond_a_transmitter_s_range_is_warned_of_and_written(tmp_path):
    # X at 130 % of its span (a column in per mille read as percent, or a wrong span): written as measured, warned of
    rec = _Rec()
    rec.outputs = {**rec.outputs, "X": np.where(np.arange(1200) == 700, 1.3, 0.55)}
    done = ingest(rec, tmp_path / "far", run_id="far")
    [warning] = done.warnings
    assert warning == ("record 17112001.txt: X reads 130.0 % of its span at 57700 s (1 of 1200 samples beyond -1.25 "
                       "to 103.125 %, where a 4-20 mA transmitter reads; the simulated runs stay within 0 to 100 %): "
                       "check the column's unit and scale in the map lublin-daily-actuator3")
    assert read_frame(load_dataset(done.directory).runs[0])["X"].max() == 1.3
    # within the range a transmitter reads (NAMUR NE 43: 3.8-20.5 mA), a little over the span is no warning
    rec.outputs = {**rec.outputs, "X": np.full(1200, 1.02)}
    assert ingest(rec, tmp_path / "near", run_id="near").warnings == ()
