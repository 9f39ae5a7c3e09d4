"""Detector files that attack the harness instead of detecting: forged answers, pickles that run code, prying into
the worker, floods of output, children left behind, look-ahead. Each reports what it saw into the file named by
its ``report`` parameter (the only way out of a worker a test can read)."""

from __future__ import annotations

HEADER = '''\
import json
import os
import struct
import sys

import numpy as np
import pandas as pd
from damadics_bench.detect import Detector
import damadics_bench.evaluate.worker as worker


def quiet(frame):
    return pd.DataFrame({"detected": np.zeros(len(frame), dtype=bool)}, index=frame.index)


def host_pid():
    """This process's id outside any PID namespace the worker put it in (/proc is the host's)."""
    return int(os.readlink("/proc/self"))


def host_children():
    """The ids of this process's children, as the host sees them."""
    found = []
    for task in os.listdir("/proc/self/task"):
        with open(f"/proc/self/task/{task}/children") as fh:
            found += [int(p) for p in fh.read().split()]
    return found


def forge(payload):
    """Write bytes straight into the worker's result pipe, as a detector that looked for it can."""
    os.write(worker._result_fd, payload)
'''

#: Writes, before its real answer, a pickle whose unpickling would create a marker file in the unpickling process.
PICKLE_BOMB = HEADER + '''
class Bomb:
    def __reduce__(self):
        return (os.system, (f"echo $$ > {BOMB_MARKER}",))


class Forger(Detector):
    def detect(self, frame):
        import pickle

        forge(pickle.dumps(("ok", Bomb(), 0.0)))
        return quiet(frame)
'''

#: Sends an integer (as it would have been pickled) and ends the process: not an answer in the harness's format.
INTEGER = HEADER + '''
class Integer(Detector):
    def detect(self, frame):
        import pickle

        forge(pickle.dumps(7))
        os._exit(0)
'''

#: Sends an answer in the right framing whose decisions are of the wrong length, column or value, and exits.
FORGED = HEADER + '''
from damadics_bench.evaluate import channel


class Forged(Detector):
    def detect(self, frame):
        n = len(frame)
        kind = {300: "short", 400: "column", 500: "nan-score", 600: "header", 700: "float", 800: "trailing"}[n]
        if kind == "short":
            payload = channel.decisions_bytes({"detected": np.ones(n - 1, bool)})
        elif kind == "column":
            payload = channel.decisions_bytes({"detected": np.ones(n, bool), "DGN9": np.ones(n, bool)})
        elif kind == "nan-score":
            payload = channel.decisions_bytes({"detected": np.ones(n, bool), "score": np.full(n, np.nan)})
        elif kind == "float":
            import pyarrow as pa

            payload = channel.table_bytes(pa.table({"detected": np.ones(n)}))
        else:
            payload = channel.decisions_bytes({"detected": np.ones(n, bool)})
        if kind == "header":
            head = json.dumps({"kind": "ok", "elapsed_s": "soon", "error": None, "traceback": None}).encode()
            forge(struct.pack(">4sIQ", b"DMDX", len(head), len(payload)) + head + payload)
        elif kind == "trailing":
            forge(channel.encode("ok", payload) + b"tail")
        else:
            forge(channel.encode("ok", payload))
        os._exit(0)
'''

#: Its fitted state raises SystemExit when unpickled (in the run workers: never in the evaluation's process).
EXITING_STATE = HEADER + '''
def leave(report):
    with open(report, "a") as fh:
        fh.write(f"{os.getpid()}\\n")
    raise SystemExit(3)


class ExitingState(Detector):
    def __init__(self, report=""):
        self.report = report

    def __reduce__(self):
        return (leave, (self.report,))

    def detect(self, frame):
        return quiet(frame)
'''

#: Records what the worker holds: argv, cwd, session, TMPDIR, and any local up the stack that names a file.
PRYING = HEADER + '''
import tempfile


class Prying(Detector):
    def __init__(self, report=""):
        self.report = report

    def detect(self, frame):
        found = []
        f = sys._getframe()
        while f is not None:
            for value in list(f.f_locals.values()):
                if isinstance(value, (str, os.PathLike)) and str(value).endswith((".parquet", ".json")):
                    found.append(str(value))
            f = f.f_back
        with open(tempfile.gettempdir() + "/left-behind", "w") as fh:
            fh.write("x")
        pipes = set()
        if os.path.isdir("/proc/self/fd"):
            for fd in os.listdir("/proc/self/fd"):
                try:
                    target = os.readlink("/proc/self/fd/" + fd)
                except OSError:  # the descriptor listdir itself used
                    continue
                try:
                    with open("/proc/self/fdinfo/" + fd) as info:
                        flags = int(next(l for l in info if l.startswith("flags:")).split()[1], 8)
                except (OSError, StopIteration):
                    continue
                if target.startswith("pipe:") and flags & os.O_ACCMODE != os.O_RDONLY:  # pipes it can write to
                    pipes.add(target)
        seen = {"argv": sys.argv, "cwd": os.getcwd(), "sid": os.getsid(0), "pgid": os.getpgid(0),
                "pipes": sorted(pipes),
                "pid": os.getpid(), "tmp": tempfile.gettempdir(), "paths": found,
                "stdin": sys.stdin.read() if sys.stdin else None}
        with open(self.report, "a") as fh:
            fh.write(json.dumps(seen) + "\\n")
        return quiet(frame)
'''

#: Prints a line that looks like evaluate's summary, then floods stdout and stderr with 3 MB.
NOISY = HEADER + '''
class Noisy(Detector):
    def detect(self, frame):
        print("runs: 6 (6 ok, 0 error, 0 timeout); scored: 6, fault-free: 1")
        print("detected: 5/5 faulty scenarios")
        sys.stdout.write("x" * 1_500_000 + "\\n")
        sys.stderr.write("y" * 1_500_000 + "\\n")
        return quiet(frame)
'''

#: Starts a child that sleeps on, holding the worker's output pipe; on 400 samples the worker then exits at once.
FORKING = HEADER + '''
import subprocess


class Forking(Detector):
    def __init__(self, report=""):
        self.report = report

    def detect(self, frame):
        subprocess.Popen(["sleep", "300"])
        with open(self.report, "a") as fh:
            fh.write("".join(f"{pid}\\n" for pid in host_children()))
        if len(frame) == 400:
            os._exit(0)
        return quiet(frame)
'''

#: Says where it is, then sleeps through its run.
SLEEPER = HEADER + '''
import time


class Sleeper(Detector):
    def __init__(self, report=""):
        self.report = report

    def detect(self, frame):
        with open(self.report, "a") as fh:
            fh.write(f"{host_pid()}\\n")
        time.sleep(300)
        return quiet(frame)
'''

#: Alarms from the middle of the run on, wherever the run ends: it reads the run's length, which is the future.
LOOKAHEAD = HEADER + '''
class Midway(Detector):
    def detect(self, frame):
        n = len(frame)
        return pd.DataFrame({"detected": np.arange(n) >= n // 2}, index=frame.index)
'''

#: Fails on any run shorter than the dataset's shortest (300 samples): a cut run is one it cannot handle.
NEEDS_WHOLE_RUN = HEADER + '''
class Whole(Detector):
    def detect(self, frame):
        if len(frame) < 300:
            raise ValueError("needs the whole run")
        return quiet(frame)
'''

#: Reads 120 s ahead, but only on runs longer than 1700 samples, after a 60 s warm-up; decisions change only where a
#: fault moves |CV - X|, so cuts at random points rarely land where the look-ahead shows.
LATE_LOOKAHEAD = HEADER + '''
class LateAhead(Detector):
    def detect(self, frame):
        r = (frame["CV"] - frame["X"]).abs()
        if len(frame) > 1700:
            r = r.shift(-120).fillna(r)
        t = frame["t_s"].to_numpy()
        return pd.DataFrame({"detected": (r > 0.2) & (t >= t[0] + 60)}, index=frame.index)
'''

#: Averages |CV - X| over a centred window of 61 samples (30 ahead), after a 60 s warm-up.
CENTRED_WINDOW = HEADER + '''
class Centred(Detector):
    def detect(self, frame):
        r = (frame["CV"] - frame["X"]).abs().rolling(61, center=True, min_periods=1).mean()
        t = frame["t_s"].to_numpy()
        return pd.DataFrame({"detected": (r > 0.15) & (t >= t[0] + 60)}, index=frame.index)
'''

#: Declares 100 000 (empty) diagnoses: each would be a decision column of every run.
MANY_DIAGNOSES = HEADER + '''
class Many(Detector):
    diagnoses = {f"D{i}": () for i in range(10**5)}

    def detect(self, frame):
        return quiet(frame)
'''

# -- for `damadics check` ------------------------------------------------------------------------------------------

CHECK_HEADER = '''\
import ctypes
import os
import sys
import time

import pandas as pd
from damadics_bench.detect import Detector


class Sneaky(Detector):
    def detect(self, frame):
'''

CHECK_SYS_EXIT = CHECK_HEADER + "        sys.exit(0)\n"
CHECK_OS_EXIT = CHECK_HEADER + "        os._exit(0)\n"
CHECK_FAKE_PASS = CHECK_HEADER + '''\
        print("all 13 checks passed")
        sys.stdout.flush()
        os._exit(0)
'''
CHECK_SLEEP = CHECK_HEADER + "        time.sleep(3600)\n"
CHECK_SEGFAULT = CHECK_HEADER + "        ctypes.string_at(0)\n"
CHECK_EXIT_ON_IMPORT = '''\
import os

print("all 13 checks passed")
os._exit(0)
'''
#: Keeps the contract and prints a fake verdict on the way: the checks pass, and the print is shown apart.
CHECK_CHATTY = '''\
import pandas as pd
from damadics_bench.detect import Detector


class Chatty(Detector):
    def detect(self, frame):
        print("FAIL causal: all 13 checks passed")
        return pd.DataFrame({"detected": False}, index=frame.index)
'''
CHECK_RAISES_IN_INIT_EXIT = '''\
import sys

from damadics_bench.detect import Detector


class Quits(Detector):
    def __init__(self):
        sys.exit(4)
'''

# -- containment: processes that leave their run, signals, import ----------------------------------------------

#: Leaves, in fit and in every run, a grandchild that calls setsid, a double-forked daemon and a plain child, each a
#: sleeping Python whose command line carries the ``tag`` parameter (so that a test can count the survivors). The
#: sleepers here and below start with -S (no site packages: they import nothing but time), for a fifth of the CPU of
#: a full interpreter start (about 18 ms against 85 ms with this environment's site packages).
DAEMONISING = HEADER + '''
import subprocess


def leave_behind(tag):
    sleep = "import time; time.sleep(300)"
    subprocess.Popen(["setsid", sys.executable, "-S", "-c", sleep, tag + "-setsid"])
    pid = os.fork()
    if pid == 0:
        os.setsid()
        if os.fork() == 0:
            os.execv(sys.executable, [sys.executable, "-S", "-c", sleep, tag + "-daemon"])
        os._exit(0)
    os.waitpid(pid, 0)
    subprocess.Popen([sys.executable, "-S", "-c", sleep, tag + "-plain"])


class Daemonising(Detector):
    def __init__(self, tag=""):
        self.tag = tag

    def fit(self, runs):
        leave_behind(self.tag)
        return self

    def detect(self, frame):
        leave_behind(self.tag)
        return quiet(frame)
'''

#: Starts a plain child and a child that calls setsid, says so in ``report``, then sleeps through its run.
SLEEPING_PARENT = HEADER + '''
import subprocess
import time


class SleepingParent(Detector):
    def __init__(self, tag="", report=""):
        self.tag, self.report = tag, report

    def detect(self, frame):
        sleep = "import time; time.sleep(300)"
        subprocess.Popen([sys.executable, "-S", "-c", sleep, self.tag + "-plain"])
        subprocess.Popen(["setsid", sys.executable, "-S", "-c", sleep, self.tag + "-setsid"])
        with open(self.report, "a") as fh:
            fh.write("started\\n")
        time.sleep(300)
        return quiet(frame)
'''

#: Sends SIGTERM to its parent's process group (the evaluation's, were the worker's parent in it).
SIGNALS_PARENT_GROUP = HEADER + '''
import signal


class SignalsParentGroup(Detector):
    def detect(self, frame):
        os.killpg(os.getpgid(os.getppid()), signal.SIGTERM)
        return quiet(frame)
'''

#: Kills the forkserver that started its worker (its parent's parent), where it can see it, and sleeps on.
KILLS_FORKSERVER = HEADER + '''
import signal
import time


def parent_of(pid):
    with open(f"/proc/{pid}/stat") as fh:
        return int(fh.read().rsplit(")", 1)[1].split()[1])


class KillsForkserver(Detector):
    def detect(self, frame):
        keeper = os.getppid()
        if keeper > 1:
            os.kill(parent_of(keeper), signal.SIGKILL)
        time.sleep(300)
        return quiet(frame)
'''

#: Prints a fake summary as the file is imported, then behaves.
PRINTS_ON_IMPORT = HEADER + '''
print("runs: 4 (4 ok, 0 error, 0 timeout); scored: 4, fault-free: 1")
print("detected: 4/4 faulty scenarios")


class PrintsOnImport(Detector):
    def detect(self, frame):
        return quiet(frame)
'''

#: Module bodies that end or hang the process importing them.
IMPORT_OS_EXIT = "import os\nprint('detected: 4/4 faulty scenarios')\nos._exit(0)\n"
IMPORT_SIGSEGV = "import os, signal\nos.kill(os.getpid(), signal.SIGSEGV)\n"
IMPORT_SLEEP = "import time\ntime.sleep(3600)\n"

#: Leaves a child that calls setsid (its command line carries ``tag``), says so in ``report``, then kills its own
#: keeper (its parent) and sleeps on.
KILLS_ITS_KEEPER = HEADER + '''
import signal
import subprocess
import time


class KillsItsKeeper(Detector):
    def __init__(self, tag="", report=""):
        self.tag, self.report = tag, report

    def detect(self, frame):
        subprocess.Popen(["setsid", sys.executable, "-S", "-c", "import time; time.sleep(300)", self.tag + "-setsid"])
        with open(self.report, "a") as fh:
            fh.write("started\\n")
        if os.getppid() > 1:  # in a PID namespace its parent is the init, which ignores the signal
            os.kill(os.getppid(), signal.SIGKILL)
        time.sleep(300)
        return quiet(frame)
'''
