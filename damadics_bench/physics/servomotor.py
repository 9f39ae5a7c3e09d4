"""Spring-and-diaphragm servomotor ("Ps/X transducer", model-spec §4.5). +x is the closing direction."""

from __future__ import annotations

from .._jit import njit
from ._util import clip


@njit
def upper_bound(f1, f2, f3, p):
    """Upper travel bound Hb [m] after sedimentation f2, clogging f1 and erosion f3 (in the model's order, §4.5).

    Parameters
    ----------
    f1 : float
        Value of fault f1 (valve clogging), clipped to [0, 1] [-].
    f2 : float
        Value of fault f2 (plug or seat sedimentation), clipped to [-1, 1] here [-].
    f3 : float
        Value of fault f3 (plug or seat erosion), clipped to [-1, 1] [-].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Upper travel bound Hb, >= 0; above the stroke when f3 > 0 [m].
    """
    s = p.stroke_m
    hb = clip(s * (1.0 - 0.2 * clip(f2, -1.0, 1.0)), 0.0, s)
    hb = clip(hb * (1.0 - clip(f1, 0.0, 1.0)), 0.0, s)
    return max(0.0, hb * (1.0 + 0.1 * clip(f3, -1.0, 1.0)))


@njit
def backlash_width(f4, f8, x_prev_m, p):
    """Stem backlash width Db [m] (§4.5): 1 % of stroke, widened by friction f4 and a twisted rod f8 (more when open).

    Parameters
    ----------
    f4 : float
        Value of fault f4 (increased valve or bushing friction), clipped to [-1, 1] and added to the fraction [-].
    f8 : float
        Value of fault f8 (twisted servomotor piston rod), clipped to [0, 1] [-].
    x_prev_m : float
        Stem displacement X of the previous major step (X_mem) [m].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Backlash width Db, in [0, stroke] [m].
    """
    s = p.stroke_m
    db = clip(s * (p.backlash_frac + clip(f4, -1.0, 1.0)), 0.0, s)
    return clip(db * (1.0 + 0.5 * clip(f8, 0.0, 1.0) * (1.0 - x_prev_m / s)), 0.0, s)


@njit
def diaphragm_area(f10, p):
    """Effective diaphragm area [m2], reduced by a perforation f10."""
    return p.diaphragm_area_m2 * (1.0 - clip(f10, 0.0, 1.0))


@njit
def spring_force(x_prev_m, f11, p):
    """Spring force [N] on the delayed displacement (preload included); f11 weakens the spring."""
    return p.spring_n_per_m * (x_prev_m + p.spring_preload_m) * (1.0 - clip(f11, 0.0, 1.0))


@njit
def stem_force(ps_pa, area_m2, plug_force_n, spring_n, v_m_s, at_upper, at_lower, p):
    """Net force on the moving parts [N]: gravity + air - plug - spring - viscous; none into a reached bound (§4.5).

    Parameters
    ----------
    ps_pa : float
        Chamber pressure Ps, relative [Pa].
    area_m2 : float
        Effective diaphragm area Aef, after f10 [m2].
    plug_force_n : float
        Force of the medium on the plug Fvc, opposing closing [N].
    spring_n : float
        Spring force Fs on the remembered displacement, preload included, after f11 [N].
    v_m_s : float
        Stem velocity v, positive when closing [m/s].
    at_upper : bool
        The displacement has reached the upper travel bound (Hb <= X) [-].
    at_lower : bool
        The displacement of the previous major step is at or below 0 (X_mem <= 0) [-].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Net force, positive in the closing direction; 0 when it would push into a reached bound [N].
    """
    f = p.moving_mass_kg * p.gravity + area_m2 * ps_pa - spring_n - p.viscous_ns_per_m * v_m_s - plug_force_n
    if (f <= 0.0 and at_lower) or (f > 0.0 and at_upper):
        return 0.0
    return f


@njit
def displacement(xbl_m, hb_m):
    """Stem displacement X [m] after backlash, held between 0 and the upper bound."""
    return min(max(xbl_m, 0.0), hb_m)
