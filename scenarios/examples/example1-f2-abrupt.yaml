# DABLib Example I (ActuatorTest_ExampleI): sedimentation f2 at full strength from 15 s, then a CV step to 1 at
# 25 s. Expected: X = 0.50 and F = 29.5 t/h before the fault, F = 8.7 t/h after it, and after the step X stops at
# 0.80 (the fault lowers the travel bound) while the flow falls to 0.
id: example1-f2-abrupt
duration_s: 50
sample_time_s: 0.1
seed: 1
noise: true
inputs:
  CV: {steps: [[0, 0.5], [25, 1.0]]}
  P1: {constant: 3.5e6}
  P2: {constant: 2.6e6}
  T1: {constant: 20.0}
faults:
  - {fault: f2, start_s: 15, strength: 1.0}
