"""Datasets: Parquet run files with provenance, and the index of a dataset directory; :func:`generate` renders
suites into one, :func:`generate_hidden` a hidden (Step II) one."""

from .folder import prepare_output
from .generate import HiddenPlan, generate, generate_hidden, plan_hidden
from .index import INDEX_NAME, read_index, write_index
from .parquet import read_metadata, read_run, write_run

__all__ = ["INDEX_NAME", "HiddenPlan", "generate", "generate_hidden", "plan_hidden", "prepare_output", "read_index",
           "read_metadata", "read_run", "write_index", "write_run"]
