"""Named parameter sets of the actuator model, as data.

``DABLIB_1_22`` is the model exactly as the DABLib v1.22 Simulink library implements it (model-spec §4.12). A
parameter set is a :class:`typing.NamedTuple`, so it is frozen, passes straight into the compiled kernel, and a
variant is ``DABLIB_1_22._replace(...)``. Any change that can move a benchmark score needs a new model id.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import ModelError, did_you_mean
from ..signals import BY_NAME

SPAN = {name: s.span for name, s in BY_NAME.items()}


def _table(*values: float) -> tuple[float, ...]:
    # Tables are tuples of floats: immutable, and the compiled kernel passes them without reference counting.
    return tuple(float(v) for v in values)


class ActuatorParams(NamedTuple):
    # positioner (model-spec §4.1-4.3, §4.6)
    filter_tau_s: float  # time constant of each of the two set-point lags [s]
    filter_input_max: float  # hardware saturation of the filter input [-]
    controller_gain: float  # P gain of the positioner [-]
    zoh_steps: int  # controller zero-order hold, in integration steps (0.035 s / 2.5 ms)
    ep_cvi: tuple[float, ...]  # E/P table: controller output [-]
    ep_out: tuple[float, ...]  # E/P table: normalised valve opening of the pneumatic amplifier [-]
    lever_m: float  # feedback lever length [m]
    lever_offset_m: float  # feedback lever initial adjustment [m]
    lever_deg_per_span: float  # feedback angle for 100 % of span [deg]
    feedback_min_m: float  # hardware bumps of the feedback path [m]
    feedback_max_m: float
    # chamber (§4.4)
    supply_pa: float  # positioner supply pressure Pz (relative) [Pa]
    supply_min_pa: float  # below this the positioner has no supply [Pa]
    gas_constant: float  # R [J/(kg K)]
    air_temperature_k: float  # T0 [K]
    dead_volume_m3: float  # V0 [m3]
    p_atm_pa: float  # atmospheric pressure [Pa]
    flow_gain: float  # supply/vent mass-flow gain [kg/(s sqrt(Pa))]
    leak_gain: float  # f9/f10 leak mass-flow gain [kg/(s sqrt(Pa))]
    p_abs_max_pa: float  # chamber pressure limit (absolute) [Pa]
    air_mass_max_kg: float  # chamber air mass limit [kg]
    # servomotor (§4.5)
    moving_mass_kg: float  # m_s [kg]
    gravity: float  # g [m/s2]
    spring_n_per_m: float  # k [N/m]
    spring_preload_m: float  # x0 [m]
    viscous_ns_per_m: float  # c [N s/m]
    diaphragm_area_m2: float  # Ae [m2]
    stroke_m: float  # nominal stroke X0N = upper travel bound Hb0 [m]
    backlash_frac: float  # stem backlash width Db0 as a fraction of stroke [-]
    pos_min_m: float  # limits of the integrated stem position [m]
    pos_max_m: float
    sensor_min_m: float  # range of the rod-displacement sensor [m]
    sensor_max_m: float
    # control valve (§4.7)
    kvs_m3_per_h: float  # Kv of the main valve [m3/h]
    kv_exponent: float  # equal-percentage exponent [-]
    kv_linear_from: float  # relative travel from which the shut-off is linear [-]
    plug_diameter_m: float  # for the plug force Fvc [m]
    vapour_a_k: float  # log10 pv = b - a/T [K]
    vapour_b: float
    rc_p1_pa: tuple[float, ...]  # critical pressure ratio table: inlet pressure [Pa]
    rc_value: tuple[float, ...]  # ... critical pressure ratio [-]
    km_travel_pct: tuple[float, ...]  # pressure recovery table: relative travel [%]
    km_value: tuple[float, ...]  # ... Km [-]
    compressibility_t_c: tuple[float, ...]  # water compressibility table: temperature [degC]
    compressibility_per_pa: tuple[float, ...]  # ... [1/Pa]
    density_t_max_c: float  # temperature clip of the density model [degC]
    # bypass (§4.9)
    bypass_kvs_m3_per_h: float
    bypass_km_travel_pct: tuple[float, ...]  # bypass pressure recovery table: relative closing travel [%]
    bypass_km_value: tuple[float, ...]  # ... Km of the bypass [-]
    # external blocks and transducer ranges (§4.10, §2.2)
    pressure_max_pa: float
    temperature_in_max_c: float
    temperature_max_c: float
    # transducer spans (§2.2): a reading is clip(value / span, 0, 1)
    span_p_pa: float
    span_t_c: float
    span_x_m: float
    span_f_t_h: float
    # noise (§4.11)
    noise_sigma: float  # Gaussian noise of every transducer [normalised]
    mains_amplitude: float  # 50 Hz interference amplitude [normalised]
    mains_hz: float
    # model extensions found by calibration (damadics_bench.effects); the defaults switch every one of them off
    static_friction_n: float = 0.0  # stem breakaway force [N]
    coulomb_friction_n: float = 0.0  # stem sliding friction [N]
    controller_dead_zone: float = 0.0  # dead zone on the positioner error [-]
    x_lag_s: float = 0.0  # X transmitter first-order lag [s]
    x_delay_s: float = 0.0  # X transmitter pure delay [s]
    f_lag_s: float = 0.0  # F transmitter first-order lag [s]
    f_delay_s: float = 0.0  # F transmitter pure delay [s]
    x_gain: float = 1.0  # X reading = gain * X + bias [-]
    x_bias: float = 0.0
    f_gain: float = 1.0  # F reading = gain * F + bias [-]
    f_bias: float = 0.0
    cv_hold_s: float = 0.0  # the controller output reaches the positioner held on this grid [s] ...
    cv_shift_s: float = 0.0  # ... and this much later than logged [s]
    seat_leak_f6: float = 0.0  # standing internal (seat) leakage, as the strength of fault f6 that gives it [-]
    play_per_c: float = 0.0  # stem play added per degC of the medium above 20 degC [fraction of stroke / degC]
    x_sat_low: float = 0.0  # X reading held within [low, high] [-]
    x_sat_high: float = 1.0
    f_sat_low: float = 0.0  # F reading held within [low, high] [-]
    f_sat_high: float = 1.0
    x_quantum: float = 0.0  # X reading on the lattice of multiples of this step (0: continuous) [-]
    f_quantum: float = 0.0  # F reading ... [-]
    x_drift_rate: float = 0.0  # X reading drift: rate [span / h] ...
    x_drift_amplitude: float = 0.0  # ... plus a slow oscillation of this amplitude [-] ...
    x_drift_period_s: float = 3600.0  # ... period [s] ...
    x_drift_phase_rad: float = 0.0  # ... and phase at t = 0 [rad]
    f_drift_rate: float = 0.0  # F reading drift, as for X
    f_drift_amplitude: float = 0.0
    f_drift_period_s: float = 3600.0
    f_drift_phase_rad: float = 0.0


DABLIB_1_22 = ActuatorParams(
    filter_tau_s=0.30,
    filter_input_max=1.024,
    controller_gain=100.0,
    zoh_steps=14,
    ep_cvi=_table(-1.00, -0.94, -0.54, 0.46, 0.86, 1.00),
    ep_out=_table(-0.55, -0.55, -0.02, 0.02, 1.00, 1.00),
    lever_m=0.0381,
    lever_offset_m=0.01905,
    lever_deg_per_span=60.0,
    feedback_min_m=-0.01,
    feedback_max_m=0.05,
    supply_pa=600_000.0,
    supply_min_pa=120_000.0,
    gas_constant=287.0,
    air_temperature_k=293.0,
    dead_volume_m3=0.0055,
    p_atm_pa=101_325.0,
    flow_gain=2.5e-6,
    leak_gain=2e-6 * 0.1,
    p_abs_max_pa=700_000.0,
    air_mass_max_kg=0.1,
    moving_mass_kg=2.0,
    gravity=9.81,
    spring_n_per_m=60_892.0,
    spring_preload_m=0.009525,
    viscous_ns_per_m=1500.0,
    diaphragm_area_m2=0.0290,
    stroke_m=0.0381,
    backlash_frac=0.01,
    pos_min_m=-0.05 * 0.0381,
    pos_max_m=1.25 * 0.0381,
    sensor_min_m=-0.25 * 0.0381,
    sensor_max_m=1.25 * 0.0381,
    kvs_m3_per_h=120.0,
    kv_exponent=5.0,
    kv_linear_from=0.975,
    plug_diameter_m=0.050,
    vapour_a_k=2141.0,
    vapour_b=10.7167,
    rc_p1_pa=_table(0, 1723763, 3447527, 6895055, 13790111, 17237639, 20685166),
    rc_value=_table(0.94, 0.87, 0.84, 0.79, 0.75, 0.725, 0.685),
    km_travel_pct=_table(0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 99, 100),
    km_value=_table(1.00, 0.95, 0.90, 0.85, 0.785, 0.725, 0.67, 0.61, 0.555, 0.50, 0.45, 0.40),
    compressibility_t_c=_table(0, 10, 20, 50, 110),
    compressibility_per_pa=_table(5.26e-10, 5.02e-10, 4.81e-10, 4.69e-10, 4.42e-10),
    density_t_max_c=110.0,
    bypass_kvs_m3_per_h=19.75,
    bypass_km_travel_pct=_table(*range(0, 101, 10)),
    bypass_km_value=_table(0.45, 0.5, 0.555, 0.61, 0.67, 0.725, 0.785, 0.85, 0.90, 0.95, 1.00),
    pressure_max_pa=4.0e6,
    temperature_in_max_c=200.0,
    temperature_max_c=300.0,
    span_p_pa=SPAN["P1"],
    span_t_c=SPAN["T1"],
    span_x_m=SPAN["X"],
    span_f_t_h=SPAN["F"],
    noise_sigma=np.sqrt(0.0025 * 2 / 1e6 / 0.0025),  # band-limited white noise: Cov / Ts = 2e-6
    mains_amplitude=0.0025,
    mains_hz=50.0,
)

#: Integration step of the reference model [s] (classical RK4, model-spec §3.1).
STEP_S = 0.0025

MODEL_ID = "dablib-1.22"
#: The registry of versioned model ids.
MODELS: dict[str, ActuatorParams] = {MODEL_ID: DABLIB_1_22}


def get_model(model_id: str) -> ActuatorParams:
    """Parameters of a registered model id; unknown ids raise with a did-you-mean."""
    try:
        return MODELS[model_id]
    except KeyError:
        hint = did_you_mean(str(model_id), list(MODELS))
        raise ModelError(f"unknown model {model_id!r}{hint}; known models: {', '.join(MODELS)}") from None
