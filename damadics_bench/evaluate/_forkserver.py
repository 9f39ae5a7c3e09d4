"""The first module the harness's forkserver imports: it moves the forkserver into a session of its own.

The forkserver forks every worker. Left in the evaluation's session and process group, it would hand a detector the
evaluation's process group one ``getppid()`` away (``os.killpg(os.getpgid(os.getppid()), SIGTERM)``). It also loads
the C library the workers call. Importing this module does nothing in any process but a forkserver that is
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

        libc()
    except OSError:
        pass
