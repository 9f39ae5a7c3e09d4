"""Datasets: Parquet run files with provenance, and the index of a dataset directory."""

from .generate import generate, prepare_output
from .hidden import HiddenPlan, generate_hidden, plan_hidden
from .index import INDEX_NAME, read_index, write_index
from .parquet import read_metadata, read_run, write_run

__all__ = ["INDEX_NAME", "HiddenPlan", "generate", "generate_hidden", "plan_hidden", "prepare_output", "read_index",
           "read_metadata", "read_run", "write_index", "write_run"]
