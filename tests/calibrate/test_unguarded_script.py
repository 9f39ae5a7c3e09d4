"""A script that calibrates with worker processes but without an ``if __name__ == "__main__":`` guard gets one error
that says so, in seconds, not a hang: each spawned worker re-runs the script and dies starting its own pool."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from ..conftest import REPO


@pytest.mark.slow
def test_an_unguarded_script_is_told_to_guard_its_work(tmp_path):
    script = tmp_path / "calibrate_me.py"
    script.write_text(textwrap.dedent(f"""\
        import sys
        sys.path.insert(0, {str(REPO)!r})
        from tests.calibrate.synthetic import measured_record
        from damadics_bench.calibrate import calibrate

        calibrate(measured_record({{}}, duration_s=3600.0), jobs=2, identifiability=False, separate=False)
        """))
    # an hour: the calibration's arguments for a worker (about 220 kB) fill the 64 kB of a pipe, where 'spawn' used to
    # write them, with the worker gone and the pipe's reading end still open in the script: that waited for ever
    # 300 s: far above the few seconds the error takes (two spawned workers, each importing the package and dying)
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 1
    assert "DamadicsError: calibration: a worker process died" in res.stderr
    assert "if __name__ == \"__main__\":" in res.stderr and "jobs=1" in res.stderr
