# Column map of Actuator 3 (boiler feed-water inflow (flow in t/h)) in an official Lublin daily file (DDMMYYYY.txt: 33 tab-separated columns
# without a header, NaN for missing, column 1 the seconds from midnight). Columns are named by their tags.
# DABLib's parameters are those of Actuator 3; for actuators 1 and 2 expect the valve characteristic to be refitted.
kind: damadics-column-map/1
id: lublin-daily-actuator3
description: Lublin daily file, Actuator 3
format: lublin-daily
time: {column: t}
signals:
  CV: {column: LC74_20CV, scale: 0.01}
  P1: {column: P74_00, scale: 1000}
  P2: {column: P74_01, scale: 1000}
  T1: {column: T74_00}
  X: {column: LC74_20X, scale: 0.01}
  F: {column: F74_00, scale: 0.025}
gaps: {max_input_gap_s: 10, settle_s: 60}
