kind: damadics-model/1
id: lublin-actuator3-calibrated
base: dablib-1.22
effects:
  valve_characteristic:
    kvs_m3_per_h: 80.14565463247165
    exponent: 4.281808168734435
  cv_sample_timing:
    hold_s: 0.0
    shift_s: 0.19854020138885708
  f_quantisation:
    step: 0.0024999999999999467
  x_quantisation:
    step: 0.0009999999999998899
disturbance:
  sample_time_s: 1.0
  window_s:
  - 1800.0
  - 3600.0
  X:
    white_rms: 0.3
    components:
    - kind: low-pass
      frequency_hz: 0.0
      width_hz: 0.04361
      rms: 0.3858
    - kind: band
      frequency_hz: 0.1705
      width_hz: 0.2211
      rms: 1.715
    - kind: spikes
      frequency_hz: 0.0
      width_hz: 0.0
      rms: 7.44
      rate_hz: 0.001667
      sizes: normal
  F:
    white_rms: 0.1414
    components:
    - kind: line
      frequency_hz: 0.3664
      width_hz: 0.0
      rms: 0.181
    - kind: low-pass
      frequency_hz: 0.0
      width_hz: 0.3152
      rms: 2.388
    - kind: band
      frequency_hz: 0.1831
      width_hz: 0.0492
      rms: 4.155
    innovations:
      kind: mixture
      weight: 0.0625
      scale: 1.617
      duration_s: 2.811
description: 'calibrated against ../shared/data/lublin-actuator3-2001-10-11.csv (map
  lublin-actuator3): valve_characteristic, cv_sample_timing, f_quantisation, x_quantisation;
  held-out RMS X 1.94 -> 1.82 %, F 5.25 -> 4.84 % of span'
