# Step I scenario of the DAMADICS benchmark (model-spec 6.5), written from the fault catalogue by
# `python -m damadics_bench.scenario.suites step1 scenarios/step1`.
id: S1-f02-IL
description: 'Step I: valve plug or seat sedimentation, incipient (IL)'
mode: IL
duration_s: 85500.0
sample_time_s: 1.0
seed: 1005
noise: true
model: dablib-1.22
inputs:
  CV:
    sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}
  P1:
    sine: {mean: 3500000.0, amplitude: 175000.0, frequency_hz: 0.1}
  P2:
    sine: {mean: 2600000.0, amplitude: 26000.0, frequency_hz: 0.3183098861837907}
  T1: {constant: 43.0}
faults:
- {fault: f2, start_s: 900.0, strength: 1.0, development_s: 86400.0, direction: 1}
benchmark: {t_on_s: 300.0, t_hor_s: 85500.0}
