# Training data of the learned isolator (baselines/learned_isolator.py): every fault at three strengths, abrupt from
# 400 s (the 400 s before are fault-free), at operating points and noise seeds that no test suite uses (Step I runs
# DGen's CV sine of mean 0.5 and amplitude 0.25 with seeds 1001-1044; the nominal suite uses seeds 101-102).
#   damadics generate baselines/learned-training.yaml --out train-faults
sweep: learned-training
id: "learn-{fault}-{strength}-{op}"
matrix:
  fault: [f1, f2, f3, f4, f5, f6, f7, f8, f9, f10, f11, f12, f13, f14, f15, f16, f17, f18, f19]
  strength: [0.2, 0.45, 0.8]
  op:
    a: {seed: 7001, inputs: {CV: {sine: {mean: 0.45, amplitude: 0.22, frequency_hz: 0.011}}}}
    b: {seed: 7002, inputs: {CV: {sine: {mean: 0.55, amplitude: 0.2, frequency_hz: 0.009}}}}
template:
  description: learned-isolator training run
  duration_s: 1200
  sample_time_s: 1.0
  noise: true
  inputs:
    CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}
    P1: {sine: {mean: 3.45e6, amplitude: 1.7e5, frequency_hz: 0.1}}
    P2: {sine: {mean: 2.62e6, amplitude: 2.6e4, frequency_hz: 0.3183098861837907}}
    T1: {constant: 45.0}
  faults: [{fault: "{fault}", start_s: 400, strength: "{strength}"}]
  benchmark: {t_on_s: 100, t_hor_s: 1200}
