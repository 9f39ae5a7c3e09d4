"""The first module the harness's forkserver imports: it moves the forkserver into a session of its own.

The forkserver forks every worker. Left in the evaluation's session and process group, it would hand a detector the
evaluation's process group one ``getppid()`` away (``os.killpg(os.getpgid(os.getppid()), SIGTERM)``). It also loads
the C library the workers call, and makes the forkserver a child subreaper, so that a keeper's orphans come to it
(see :func:`damadics_bench.evaluate.harness._sweep`). Importing this module does nothing in any process but a forkserver that is
starting.
"""

from __future__ import annotations

import os
import sys


def _in_forkserver() -> bool:
    forkserver = sys.modules.get("multiprocessing.forkserver")
    main = getattr(forkserver, "main", None)
    code = getattr(main, "__code__", None)
    frame = sys._getframe()
    while frame is not None:
        if frame.f_code is code:
            return True
        frame = frame.f_back
    return False


if _in_forkserver():
    if os.getsid(0) != os.getpid():
        os.setsid()
    try:  # found once here, so that the workers it forks do not each look for it
        from .._pool import libc

        # a child subreaper: what a keeper killed before its time leaves comes here, where the harness finds it
        libc().prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        pass
    import warnings

    # the forkserver reaps those orphans as they die, and would warn about each on the evaluation's stderr
    warnings.filterwarnings("ignore", message="forkserver: waitpid returned unexpected pid")
