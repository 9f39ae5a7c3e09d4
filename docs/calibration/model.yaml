kind: damadics-model/1
id: lublin-actuator3-calibrated
base: dablib-1.22
effects:
  valve_characteristic:
    kvs_m3_per_h: 80.12127555931625
    exponent: 4.281851589859212
  cv_sample_timing:
    hold_s: 0.0
    shift_s: 0.19608377182806258
description: 'calibrated against ../shared/data/lublin-actuator3-2001-10-11.csv (map
  lublin-actuator3): valve_characteristic, cv_sample_timing; held-out RMS X 1.94 ->
  1.83 %, F 5.27 -> 4.87 % of span'
