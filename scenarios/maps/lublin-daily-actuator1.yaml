# Column map of Actuator 1 (juice inflow of the 1st evaporator (flow in m3/h, compared at 1 t/m3)) in an official Lublin daily file (DDMMYYYY.txt: 33 tab-separated columns
# without a header, NaN for missing, column 1 the seconds from midnight). Columns are named by their tags.
# DABLib's parameters are those of Actuator 3; for actuators 1 and 2 expect the valve characteristic to be refitted.
kind: damadics-column-map/1
id: lublin-daily-actuator1
description: Lublin daily file, Actuator 1
format: lublin-daily
time: {column: t}
signals:
  CV: {column: LC51_03CV, scale: 0.01}
  P1: {column: P51_05, scale: 1000}
  P2: {column: P51_06, scale: 1000}
  T1: {column: T51_01}
  X: {column: LC51_03X, scale: 0.01}
  F: {column: F51_01, scale: 0.025}
gaps: {max_input_gap_s: 10, settle_s: 60}
