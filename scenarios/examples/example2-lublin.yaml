# DABLib Example II: the model driven by one measured hour of Actuator 3 of the Lublin sugar factory
# (11 Oct 2001). Set DAMADICS_DATA to the folder holding lublin-actuator3-2001-10-11.csv. The record's inputs are
# replayed through its column map (scenarios/maps/lublin-actuator3.yaml): columns, units and gaps are the map's.
id: example2-lublin
duration_s: 3600
sample_time_s: 1.0
seed: 1
noise: false
inputs:
  record: {path: "${DAMADICS_DATA}/lublin-actuator3-2001-10-11.csv", map: lublin-actuator3}
