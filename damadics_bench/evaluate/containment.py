"""How a worker's whole process tree is made to end with its run, and kept from signalling the evaluation.

A worker (see :mod:`.worker`) is a small *keeper* process that runs no user code. It starts a session of its own,
dies with its parent, and then contains the job it runs in one of three ways, the strongest the kernel allows:

``pid-namespace``
    The keeper enters a new PID namespace (in a new user namespace when the process has no right to make one
    alone) and forks an *init* (PID 1 of the namespace), which forks the job. When the init ends, the kernel kills
    every process of the namespace, however it daemonised (``setsid``, a double fork). The init dies with the
    keeper. Inside, the detector sees only its own processes: it cannot name, and so cannot signal, the
    evaluation, the forkserver or another run.
``subreaper``
    The keeper is a child subreaper (``prctl(PR_SET_CHILD_SUBREAPER)``): a process orphaned below it (a double-forked
    daemon) becomes its child instead of init's. When the job ends, or the keeper is told to stop, it kills every
    process below it until none is left. A keeper that the job kills hands its orphans to the forkserver, a
    subreaper too, and the evaluation kills them (:func:`damadics_bench.evaluate.harness._sweep`).
``process-group``
    Elsewhere (not Linux): the job's process group is killed when its run ends; a child that leaves the group
    survives.

The evaluation is never in a worker's session or process group: the forkserver that forks the keepers leaves the
evaluation's session as it starts (:mod:`._forkserver`), and each keeper and job starts a session of its own.
"""

from __future__ import annotations

import functools
import os
import signal
import sys
import time

from .._pool import libc

PID_NAMESPACE, SUBREAPER, PROCESS_GROUP = "pid-namespace", "subreaper", "process-group"
CLONE_NEWUSER, CLONE_NEWPID = 0x10000000, 0x20000000  # from <linux/sched.h>
PR_SET_CHILD_SUBREAPER = 36  # from <linux/prctl.h>
#: Rounds of "find every process below the keeper, kill it, reap" before the keeper gives up (each round kills all
#: it finds, so only a process forking faster than SIGKILL lands needs a second one).
KILL_ROUNDS = 200

_WHAT = {
    PID_NAMESPACE: "each worker's processes live in a PID namespace of their own, all killed by the kernel when the "
                   "run ends; a detector sees no process outside it",
    SUBREAPER: "each worker's keeper process adopts every process orphaned below it (child subreaper) and kills "
               "them all when the run ends",
    PROCESS_GROUP: "each worker's process group is killed when the run ends; a child that leaves the group survives",
}


def _unshare_pid() -> bool:
    """Put this process's future children in a new PID namespace (in a new user namespace when needed)."""
    try:
        c = libc()
        if c.unshare(CLONE_NEWPID) == 0:
            return True
        uid, gid = os.geteuid(), os.getegid()
        if c.unshare(CLONE_NEWUSER | CLONE_NEWPID) != 0:
            return False
    except (OSError, AttributeError):
        return False
    try:  # the same user and group inside, so that files keep their owners
        with open("/proc/self/setgroups", "w") as fh:
            fh.write("deny")
        with open("/proc/self/uid_map", "w") as fh:
            fh.write(f"{uid} {uid} 1")
        with open("/proc/self/gid_map", "w") as fh:
            fh.write(f"{gid} {gid} 1")
    except OSError:
        pass  # unmapped ids read as "nobody" inside; the namespace holds all the same
    return True


def _subreaper() -> bool:
    try:
        return libc().prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


MODES = (PID_NAMESPACE, SUBREAPER, PROCESS_GROUP)  # strongest first
#: Environment variable that asks for a weaker containment than the machine allows (never a stronger one).
ENV_VAR = "DAMADICS_CONTAINMENT"


def available() -> str:
    """The containment the workers use: the strongest the machine allows, or the weaker one :data:`ENV_VAR` names."""
    best = _strongest()
    asked = os.environ.get(ENV_VAR, "").strip()
    if asked in MODES and MODES.index(asked) > MODES.index(best):
        return asked
    return best


@functools.lru_cache(maxsize=1)
def _strongest() -> str:
    """The strongest containment this machine allows (found once, in a short-lived child process)."""
    if not sys.platform.startswith("linux"):
        return PROCESS_GROUP
    try:
        libc()  # loaded here: the child below only calls it
    except OSError:
        return PROCESS_GROUP
    pid = os.fork()
    if pid == 0:  # the child only calls the kernel and exits
        code = 3
        try:
            if _unshare_pid():
                inner = os.fork()
                if inner == 0:
                    os._exit(0 if os.getpid() == 1 else 1)
                _, status = os.waitpid(inner, 0)
                code = 0 if os.waitstatus_to_exitcode(status) == 0 else 3
            if code != 0:
                code = 1 if _subreaper() else 2
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    return {0: PID_NAMESPACE, 1: SUBREAPER}.get(os.waitstatus_to_exitcode(status), PROCESS_GROUP)


def enter(wanted: str) -> str:
    """In the keeper, before it forks: set up ``wanted`` containment (or the next weaker one); what is in force."""
    if wanted == PID_NAMESPACE and _unshare_pid():
        return PID_NAMESPACE
    if wanted in (PID_NAMESPACE, SUBREAPER) and _subreaper():
        return SUBREAPER
    return PROCESS_GROUP


def describe(mode: str, forkserver_apart: bool | None = None) -> dict:
    """The containment record of the results: its mode, what it means, and whether the evaluation's session is apart
    from the workers'."""
    doc = {"mode": mode, "meaning": _WHAT[mode]}
    if forkserver_apart is not None:
        doc["evaluation_session_apart"] = forkserver_apart
    return doc


def _children_map() -> dict[int, list[int]]:
    """{parent pid: [pids of its children]} of every process this user can see, from /proc. Children that have ended
    but are not reaped yet (zombies) are listed too: a live process read before its parent died still names that
    parent, and is found through it."""
    tree: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as fh:
                fields = fh.read().rsplit(b")", 1)[1].split()
        except OSError:
            continue
        tree.setdefault(int(fields[1]), []).append(int(entry))
    return tree


def children(parent: int) -> list[int]:
    """Children of ``parent`` (zombies included)."""
    return _children_map().get(parent, [])


def below(roots, tree: dict[int, list[int]] | None = None) -> list[int]:
    """``roots`` and every process below them (zombies included), from one look at /proc (or ``tree``)."""
    tree = _children_map() if tree is None else tree
    found, todo = [], list(roots)
    while todo:
        pid = todo.pop()
        found.append(pid)
        todo.extend(tree.get(pid, []))
    return found


def descendants(root: int) -> list[int]:
    """Processes below ``root`` (zombies included)."""
    return below([root])[1:]


def reap() -> None:
    """Collect every child of this process that has ended."""
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def kill_below(root: int) -> int:
    """Kill every process below ``root`` (this process, a child subreaper) until none is left, not even one that has
    ended and waits to be reaped; how many kill signals were sent."""
    killed = 0
    for _ in range(KILL_ROUNDS):
        found = descendants(root)
        if not found:
            break
        for pid in found:
            try:
                os.kill(pid, signal.SIGKILL)  # a no-op on a zombie
                killed += 1
            except OSError:
                pass
        time.sleep(0.005)
        reap()
    reap()
    return killed
