"""Names of ``damadics_bench.calibrate`` for type checkers: the module loads them lazily (written by tests/architecture/test_typing.py)."""

from .pipeline import Calibration as Calibration, calibrate as calibrate
from .records import ColumnMap as ColumnMap, Record as Record, load_column_map as load_column_map, read_lublin_daily as read_lublin_daily, read_record as read_record, record_from_frame as record_from_frame
from .report import write_report as write_report

__all__ = ['Calibration', 'ColumnMap', 'Record', 'calibrate', 'load_column_map', 'read_lublin_daily', 'read_record', 'record_from_frame', 'write_report']
