kind: damadics-model/1
id: lublin-actuator3-calibrated
base: dablib-1.22
effects:
  valve_characteristic:
    kvs_m3_per_h: 80.25649747436792
    exponent: 4.28666730954609
  cv_sample_timing:
    hold_s: 0.0
    shift_s: 0.28809952220181767
  positioner_parameters:
    gain: 198.3420792125958
    supply_pa: 799999.9998524183
    spring_preload_m: 0.015826018611204393
    spring_n_per_m: 79588.20183380056
description: 'calibrated against ../shared/data/lublin-actuator3-2001-10-11.csv
  (map lublin-actuator3): valve_characteristic, cv_sample_timing, positioner_parameters;
  held-out RMS X 1.94 -> 1.72 %, F 5.27 -> 4.72 % of span'
