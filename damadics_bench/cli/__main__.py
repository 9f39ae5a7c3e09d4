"""``python -m damadics_bench.cli``: the ``damadics`` command."""

from . import main

main()
