# Column map of this package's own run files (damadics simulate / generate): measurements normalised to the
# transducer spans (damadics_bench.signals): P1', P2' over 4 MPa, T1' over 200 degC; CV, X' and F' are used as
# they are. Calibrating a generated run closes the loop: a model file in, the same effects out.
kind: damadics-column-map/1
id: damadics-run
description: a run file written by damadics simulate or damadics generate
time: {column: t_s}
signals:
  CV: {column: CV}
  P1: {column: P1, scale: 4.0e6}
  P2: {column: P2, scale: 4.0e6}
  T1: {column: T1, scale: 200}
  X: {column: X}
  F: {column: F}
gaps: {max_input_gap_s: 10, settle_s: 60}
