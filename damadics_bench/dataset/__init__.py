"""Datasets: Parquet run files with provenance, and the index of a dataset directory."""

from .index import INDEX_NAME, read_index, write_index
from .parquet import read_metadata, read_run, write_run

__all__ = ["INDEX_NAME", "read_index", "read_metadata", "read_run", "write_index", "write_run"]
