# Column map of Actuator 2 (juice outflow of the 5th evaporator (flow in m3/h, compared at 1 t/m3)) in an official Lublin daily file (DDMMYYYY.txt: 33 tab-separated columns
# without a header, NaN for missing, column 1 the seconds from midnight). Columns are named by their tags.
# DABLib's parameters are those of Actuator 3; for actuators 1 and 2 expect the valve characteristic to be refitted.
kind: damadics-column-map/1
id: lublin-daily-actuator2
description: Lublin daily file, Actuator 2
format: lublin-daily
time: {column: t}
signals:
  CV: {column: FC57_03CV, scale: 0.01}
  P1: {column: P57_03, scale: 1000}
  P2: {column: P57_04, scale: 1000}
  T1: {column: T57_03}
  X: {column: FC57_03X, scale: 0.01}
  F: {column: FC57_03PV, scale: 0.025}
gaps: {max_input_gap_s: 10, settle_s: 60}
