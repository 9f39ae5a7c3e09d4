"""damadics-bench: the DAMADICS actuator benchmark in Python.

The pipeline::

    scenario (YAML) -> simulate -> dataset (Parquet) -> detect (user plug-in) -> score (tables)
"""

__version__ = "0.1.0"
