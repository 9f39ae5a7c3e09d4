"""Model extensions (effects) that calibration can add to the DABLib model; every one is off by default.

An effect is a named group of parameters of :class:`~damadics_bench.physics.parameters.ActuatorParams`, with the
value that switches it off (the DABLib value or a neutral one), physical bounds for fitting, and its physics in
one paragraph. ``dablib-1.22`` is the model with every effect off, bit for bit. A calibrated model is a base model
id plus effect parameters, stored as YAML (:mod:`.model_file`) and usable as ``model:`` in any scenario, with the
disturbance the calibration measured (:mod:`.disturbance`: white noise, lines, bands, low-pass noise, spikes, and
heavy-tailed innovations), which noisy simulations replay. Each effect names the kinds of residual structure it
explains (``Effect.explains``; :func:`~.library.explained_by` goes the other way).
"""

from .library import EFFECTS, Effect, EffectParameter, get_effect, with_effects
from .disturbance import Component, Disturbance, Innovations, SignalDisturbance
from .model_file import CalibratedModel, load_model_file, write_model_file

__all__ = ["EFFECTS", "CalibratedModel", "Component", "Disturbance", "Effect", "EffectParameter", "Innovations",
           "SignalDisturbance", "get_effect", "load_model_file", "with_effects", "write_model_file"]
