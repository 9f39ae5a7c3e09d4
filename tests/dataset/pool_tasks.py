"""Tasks for the process-pool tests of test_generate_stop.py, in a module of their own that imports nothing heavy:
each spawned worker imports the module of the function it runs, and the test module's imports (the command line,
pytest) would cost every worker about a second."""

from __future__ import annotations

import os


def fails_on_one_and_two(i):
    """Ends its process on 1, raises on 2, else ``10 * i``."""
    if i == 1:
        os._exit(9)
    if i == 2:
        raise ValueError("two")
    return i * 10


def exits_on_odd(i):
    if i % 2:
        os._exit(9)
    return i


_OFFSET = [0]


def square_plus_offset(x):
    return x * x + _OFFSET[0]


def set_offset(offset):
    _OFFSET[0] = offset


class Bulky:
    """An argument whose repr runs over many lines, as a numpy array's does."""

    def __repr__(self):
        return "Bulky([" + ",\n       ".join(str(float(i)) for i in range(10_000)) + "])"


def exits_holding(data, label):
    """Ends its process, whatever ``data`` and ``label``."""
    os._exit(9)


def exits_starting(log):
    """An initializer that notes its process in the file ``log``, then ends it."""
    with open(log, "a") as fh:
        fh.write(f"{os.getpid()}\n")
    os._exit(3)


def exits_the_first_time(marker):
    """An initializer that ends its process when the file ``marker`` does not exist yet, and creates it."""
    if not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(3)
