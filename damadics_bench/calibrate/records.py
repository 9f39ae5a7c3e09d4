"""The measured records calibration works on: the names it uses from :mod:`damadics_bench.measured`, where the
column maps, the one file reader and the gap policy live (this module holds no code of its own)."""

from ..measured.records import (  # noqa: F401  (re-exported)
    CV_SLACK,
    INPUT_SIGNALS,
    LUBLIN_ACTUATORS,
    LUBLIN_DAILY_COLUMNS,
    MAX_GRID_FACTOR,
    OUTPUT_SIGNALS,
    PLAUSIBLE,
    SIGNALS,
    ColumnMap,
    ColumnSpec,
    Record,
    column_map_from_dict,
    column_map_json_schema,
    load_column_map,
    out_of_range,
    lublin_daily_map,
    read_lublin_daily,
    read_record,
    record_from_frame,
    shipped_map_names,
    shipped_maps_dir,
    span_fraction,
)
