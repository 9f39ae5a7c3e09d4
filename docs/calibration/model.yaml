kind: damadics-model/1
id: lublin-actuator3-calibrated
base: dablib-1.22
effects:
  valve_characteristic:
    kvs_m3_per_h: 80.13504379281339
    exponent: 4.282602435954543
  cv_sample_timing:
    hold_s: 0.0
    shift_s: 0.19503117643569912
disturbance:
  sample_time_s: 1.0
  window_s:
  - 1800.0
  - 3600.0
  X:
    white_rms: 0.1414
    components:
    - kind: band
      frequency_hz: 0.1645
      width_hz: 0.2331
      rms: 1.786
  F:
    white_rms: 0.1414
    components:
    - kind: line
      frequency_hz: 0.3664
      width_hz: 0.0
      rms: 0.1777
    - kind: low-pass
      frequency_hz: 0.0
      width_hz: 0.3147
      rms: 2.355
    - kind: band
      frequency_hz: 0.1832
      width_hz: 0.04932
      rms: 4.18
description: 'calibrated against ../shared/data/lublin-actuator3-2001-10-11.csv (map
  lublin-actuator3): valve_characteristic, cv_sample_timing; held-out RMS X 1.94 ->
  1.82 %, F 5.25 -> 4.84 % of span'
