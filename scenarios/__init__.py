"""Shipped scenario suites (installed as ``damadics_bench.scenarios``): step1/, nominal/, examples/."""
