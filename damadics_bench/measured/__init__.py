"""Measured data: the one reader of measured and recorded files (:mod:`.files`), column maps and the records read
through them (:mod:`.records`), and the checks a record passes before a model is fitted to it (:mod:`.sanity`).

Scenarios take inputs from these files (``file:`` columns, ``record:`` replays through a column map); calibration
reads its records here. The package sits between ``simulate`` and ``scenario``: it builds run specs from records,
and reads files for both layers above it.
"""

from .files import DataFile, load_column, read_table
from .records import (
    INPUT_SIGNALS,
    OUTPUT_SIGNALS,
    SIGNALS,
    ColumnMap,
    Record,
    column_map_from_dict,
    column_map_json_schema,
    load_column_map,
    read_lublin_daily,
    read_record,
    record_from_frame,
)

__all__ = ["INPUT_SIGNALS", "OUTPUT_SIGNALS", "SIGNALS", "ColumnMap", "DataFile", "Record", "column_map_from_dict",
           "column_map_json_schema", "load_column", "load_column_map", "read_lublin_daily", "read_record",
           "read_table", "record_from_frame"]
