# DABLib Example III: the benchmark data generator (DGen) with f13 incipient, as in the conformance trace.
id: f13-incipient-example
duration_s: 1725
sample_time_s: 1.0
seed: 7
noise: true
model: dablib-1.22
inputs:
  CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}
  P1: {sine: {mean: 3.5e6, amplitude: 1.75e5, frequency_hz: 0.1}}
  P2: {sine: {mean: 2.6e6, amplitude: 2.6e4, frequency_hz: 0.3183098861837907}}
  T1: {constant: 43.0}
faults:
  - {fault: f13, start_s: 900, strength: 1.0, development_s: 900}
benchmark: {t_on_s: 300, t_hor_s: 1725}
