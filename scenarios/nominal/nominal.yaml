# Fault-free training runs for fitting detectors: the DGen excitation around four operating points, two noise
# seeds each (8 runs, 8 simulated hours).
sweep: nominal
id: "nominal-{op}-seed{seed}"
matrix:
  seed: [101, 102]
  op:
    dgen: {}
    low: {inputs: {CV: {sine: {mean: 0.35, amplitude: 0.15, frequency_hz: 0.01}}}}
    high: {inputs: {CV: {sine: {mean: 0.65, amplitude: 0.15, frequency_hz: 0.007}}}}
    warm-low-dp:
      inputs:
        P2: {sine: {mean: 3.0e6, amplitude: 2.6e4, frequency_hz: 0.3183098861837907}}
        T1: {constant: 80.0}
template:
  description: fault-free DGen-style excitation
  duration_s: 3600
  sample_time_s: 1.0
  seed: "{seed}"
  noise: true
  inputs:
    CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}
    P1: {sine: {mean: 3.5e6, amplitude: 1.75e5, frequency_hz: 0.1}}
    P2: {sine: {mean: 2.6e6, amplitude: 2.6e4, frequency_hz: 0.3183098861837907}}
    T1: {constant: 43.0}
