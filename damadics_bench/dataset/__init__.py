"""Datasets: Parquet run files with provenance."""

from .parquet import read_metadata, read_run, write_run

__all__ = ["read_metadata", "read_run", "write_run"]
