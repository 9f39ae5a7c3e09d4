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
description: 'calibrated against ../shared/data/lublin-actuator3-2001-10-11.csv (map
  lublin-actuator3): valve_characteristic, cv_sample_timing; held-out RMS X 1.94 ->
  1.82 %, F 5.25 -> 4.84 % of span'
