"""Defaults of an evaluation, in a module of their own so that the command line can show them without loading the
harness: the per-run and fit time limits, and the regression gate's tolerances."""

#: Wall-time limit of one run's ``detect`` [s]: generous for a Step I run of 1 s samples (IL runs hold ~86 000).
DEFAULT_TIMEOUT_S = 600.0
#: Wall-time limit of ``fit`` [s].
DEFAULT_FIT_TIMEOUT_S = 1800.0
#: Growth of a scenario's median t_dt [s] beyond which it is a regression: five samples at the benchmark's 1 s.
DEFAULT_T_DT_S = 5.0
#: Growth of the false-alarm rate r_fd [-] beyond which it is a regression: one percentage point.
DEFAULT_R_FD = 0.01
#: Runs of an evaluation that the causality probe runs again, cut short at random points (one extra job each).
DEFAULT_PROBE_RUNS = 2
#: Seed of the probe's choice of runs and cut points: the same probe for every ``--jobs``.
DEFAULT_PROBE_SEED = 0
#: Wall-time limit of all of `damadics check` together [s]: the checks fit twice (or three times) and detect about
#: 15 times, so twice the limit of one fit; a loaded machine may take minutes where an idle one takes seconds.
DEFAULT_CHECK_TIMEOUT_S = 2 * DEFAULT_FIT_TIMEOUT_S
