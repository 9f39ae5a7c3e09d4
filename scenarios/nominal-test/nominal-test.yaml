# Fault-free test runs for measuring false alarms: operating points and seeds that the training suite `nominal`
# does not hold, twelve one-hour runs. False alarms are counted from 300 s, as in Step I: every run starts from rest
# (the stem at 0 with CV at its mean), and the first seconds of the stem catching up are the simulation's start, not
# the plant's behaviour. That leaves 11 scored hours: a rate of one false alarm per hour is then seen about eleven
# times, within roughly +-30 % at one standard deviation of a Poisson count.
sweep: nominal-test
id: "nominal-test-{op}-seed{seed}"
matrix:
  seed: [301, 302, 303]
  op:
    mid: {inputs: {CV: {sine: {mean: 0.55, amplitude: 0.2, frequency_hz: 0.008}}}}
    low-p1: {inputs: {P1: {sine: {mean: 3.2e6, amplitude: 1.5e5, frequency_hz: 0.12}}}}
    hot: {inputs: {T1: {constant: 100.0}, CV: {sine: {mean: 0.6, amplitude: 0.15, frequency_hz: 0.012}}}}
    slow-wide:
      inputs:
        CV: {sine: {mean: 0.45, amplitude: 0.3, frequency_hz: 0.004}}
        T1: {constant: 60.0}
template:
  description: fault-free test excitation (operating points outside the training suite)
  duration_s: 3600
  sample_time_s: 1.0
  seed: "{seed}"
  noise: true
  benchmark: {t_on_s: 300.0, t_hor_s: 3600.0}
  inputs:
    CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}
    P1: {sine: {mean: 3.5e6, amplitude: 1.75e5, frequency_hz: 0.1}}
    P2: {sine: {mean: 2.6e6, amplitude: 2.6e4, frequency_hz: 0.3183098861837907}}
    T1: {constant: 43.0}
