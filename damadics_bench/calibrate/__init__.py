"""Calibration: close the loop between the model and measured data.

Read a measured record through a column map (:mod:`.records`), drive the model with its measured inputs and take
the residuals of X and F (:mod:`.residuals`), diagnose their structure (:mod:`.diagnose`), fit the candidate
effects of :data:`damadics_bench.effects.EFFECTS` on a fit window and judge them on a held-out window
(:mod:`.fit`), name for each selected effect the candidates the data cannot tell from it (:mod:`.identify`) and the
short test run that would separate them (:mod:`.separate`), measure what the chosen model leaves as a disturbance
the simulator can replay (:mod:`.disturbance_fit`, its spectra in :mod:`.spectra`), test whether the chosen model
explains the record or only beats the other candidates (:mod:`.adequacy`), propose a readable term for what the
library lacks (:mod:`.discover`), and write the report (:mod:`.report`, its words in :mod:`.explain`) and the
calibrated model file.

>>> from damadics_bench.calibrate import read_record, calibrate, write_report      # doctest: +SKIP
>>> cal = calibrate(read_record("lublin-actuator3-2001-10-11.csv", "lublin-actuator3"))  # doctest: +SKIP
>>> write_report(cal, "calibration/")                                               # doctest: +SKIP
"""

from .._lazy import lazy_exports

# lazy (PEP 562), so that a worker process that needs the fit alone (calibrate.fit) does not import the pipeline,
# the report, the diagnosis and the adequacy test (scipy.ndimage and the report's helpers among them)
_EXPORTS = {
    **{name: (".pipeline", name) for name in ("Calibration", "calibrate")},
    **{name: (".records", name) for name in ("ColumnMap", "Record", "load_column_map", "read_lublin_daily",
                                             "read_record", "record_from_frame")},
    "write_report": (".report", "write_report"),
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
