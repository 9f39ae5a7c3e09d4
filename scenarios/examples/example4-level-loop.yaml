# DABLib Example IV: the actuator fills a 20 m2 tank whose level a PI controller holds at 1 m (0.5 of the 2 m
# level span). In a closed loop, CV is the level set point and P1, P2 are disturbances added to the pipe model.
# The bypass opens (f18) at 600 s: the controller closes the main valve to make up for it.
id: example4-level-loop
duration_s: 1800
seed: 4
inputs:
  CV: {constant: 0.5}
  P1: {constant: 0.0}
  P2: {constant: 0.0}
  T1: {constant: 43.0}
closed_loop: {controller: PI, gain: 100, lag_s: 0.5, integral_time_s: 60}
faults:
  - {fault: f18, start_s: 600, strength: 0.25}
benchmark: {t_on_s: 300, t_hor_s: 1800}
