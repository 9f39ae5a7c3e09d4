# Test run that separates valve_characteristic from f_sensor_gain_bias: steps 5-95 %, each held 30 s.
# Predicted separation of the two readings' outputs, after either refits its parameters: 0.28 noise sigma RMS
# (X 0.00, F 0.28; noise sigma X 1.82 %, F 4.84 % of span).
# Run it on the plant at this operating point, record CV, P1, P2, T1, X, F, and calibrate again.
id: separate-valve_characteristic-f_sensor_gain_bias
description: 'test run that tells valve_characteristic from f_sensor_gain_bias: steps 5-95 %, each held 30 s'
duration_s: 900.0
sample_time_s: 1.0
seed: 1
noise: true
model: model.yaml
inputs:
  CV:
    piecewise_linear:
      points:
      - [0.0, 0.603]
      - [60.0, 0.603]
      - [63.0, 0.95]
      - [90.0, 0.95]
      - [93.0, 0.05]
      - [120.0, 0.05]
      - [123.0, 0.603]
      - [126.0, 0.95]
      - [153.0, 0.95]
      - [156.0, 0.05]
      - [183.0, 0.05]
      - [186.0, 0.603]
      - [189.0, 0.95]
      - [216.0, 0.95]
      - [219.0, 0.05]
      - [246.0, 0.05]
      - [249.0, 0.603]
      - [252.0, 0.95]
      - [279.0, 0.95]
      - [282.0, 0.05]
      - [309.0, 0.05]
      - [312.0, 0.603]
      - [315.0, 0.95]
      - [342.0, 0.95]
      - [345.0, 0.05]
      - [372.0, 0.05]
      - [375.0, 0.603]
      - [378.0, 0.95]
      - [405.0, 0.95]
      - [408.0, 0.05]
      - [435.0, 0.05]
      - [438.0, 0.603]
      - [441.0, 0.95]
      - [468.0, 0.95]
      - [471.0, 0.05]
      - [498.0, 0.05]
      - [501.0, 0.603]
      - [504.0, 0.95]
      - [531.0, 0.95]
      - [534.0, 0.05]
      - [561.0, 0.05]
      - [564.0, 0.603]
      - [567.0, 0.95]
      - [594.0, 0.95]
      - [597.0, 0.05]
      - [624.0, 0.05]
      - [627.0, 0.603]
      - [630.0, 0.95]
      - [657.0, 0.95]
      - [660.0, 0.05]
      - [687.0, 0.05]
      - [690.0, 0.603]
      - [693.0, 0.95]
      - [720.0, 0.95]
      - [723.0, 0.05]
      - [750.0, 0.05]
      - [753.0, 0.603]
      - [756.0, 0.95]
      - [783.0, 0.95]
      - [786.0, 0.05]
      - [813.0, 0.05]
      - [816.0, 0.603]
      - [819.0, 0.95]
      - [846.0, 0.95]
      - [849.0, 0.05]
      - [876.0, 0.05]
      - [879.0, 0.603]
      - [882.0, 0.95]
  P1: {constant: 3558500.0}
  P2: {constant: 2617800.0}
  T1: {constant: 100.7}
