# DABLib Example II: the model driven by one measured hour of Actuator 3 of the Lublin sugar factory
# (11 Oct 2001). Set DAMADICS_DATA to the folder holding lublin-actuator3-2001-10-11.csv.
id: example2-lublin
duration_s: 3600
sample_time_s: 1.0
seed: 1
noise: false
inputs:
  CV: {file: {path: "${DAMADICS_DATA}/lublin-actuator3-2001-10-11.csv", column: CV_percent, scale: 0.01}}
  P1: {file: {path: "${DAMADICS_DATA}/lublin-actuator3-2001-10-11.csv", column: P1_kPa, scale: 1000}}
  P2: {file: {path: "${DAMADICS_DATA}/lublin-actuator3-2001-10-11.csv", column: P2_kPa, scale: 1000}}
  T1: {file: {path: "${DAMADICS_DATA}/lublin-actuator3-2001-10-11.csv", column: T1_degC}}
