# Column map of the one-hour record of Actuator 3 (LC74_20, boiler feed-water inflow) of the Lublin sugar factory,
# 11 Oct 2001 (lublin-actuator3-2001-10-11.csv, DABLib's OneHourTestData_ExampleII.mat with named columns).
# The scales are those of DABLib's validation model (model-spec §9.1): kPa -> Pa, % -> [0, 1], t/h -> / 40 t/h.
kind: damadics-column-map/1
id: lublin-actuator3
description: Lublin sugar factory, Actuator 3, one-hour record of 11 Oct 2001 (1 s sampling)
# format: from the file suffix (.csv, or .parquet for the same columns in Parquet)
time: {column: t_s}
signals:
  CV: {column: CV_percent, scale: 0.01}
  P1: {column: P1_kPa, scale: 1000}
  P2: {column: P2_kPa, scale: 1000}
  T1: {column: T1_degC}
  X: {column: X_percent, scale: 0.01}
  F: {column: F_t_per_h, scale: 0.025}
gaps: {max_input_gap_s: 10, settle_s: 60}
