"""Calibration: close the loop between the model and measured data.

Read a measured record through a column map (:mod:`.records`), drive the model with its measured inputs and take
the residuals of X and F (:mod:`.residuals`), and diagnose their structure (:mod:`.diagnose`).
"""

from .records import ColumnMap, Record, load_column_map, read_lublin_daily, read_record, record_from_frame

__all__ = ["ColumnMap", "Record", "load_column_map", "read_lublin_daily", "read_record", "record_from_frame"]
