"""Calibrated model files: a base model id plus effect parameters, in YAML.

```yaml
kind: damadics-model/1
id: lublin-a3-calibrated
base: dablib-1.22
effects:
  stick_slip_friction: {static_n: 420.0, coulomb_n: 300.0}
  f_sensor_gain_bias: {gain: 1.04, bias: 0.01}
disturbance:                # optional: what the model leaves in the residuals (.disturbance)
  F:
    white_rms: 2.9
    components:
      - {kind: band, frequency_hz: 0.18, width_hz: 0.04, rms: 3.1}
```
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Optional

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .._files import atomic_write_text
from .._validation import Number, describe, fail, format_errors, json_schema
from .._yaml import read_yaml_file
from ..errors import ModelError
from ..physics.parameters import MODEL_ID, ActuatorParams, get_model
from .library import with_effects
from .disturbance import Disturbance, DisturbanceSpec

MODEL_KIND = "damadics-model/1"

class ModelFile(BaseModel):
    """The format of a calibrated model file (validated on load; ``damadics schema --kind model``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["damadics-model/1"] = Field(description="format and version of the file")
    id: Optional[str] = Field(None, description="model id (default: the file name)")
    base: str = Field(MODEL_ID, description="the registered model the effects are added to")
    description: str = ""
    effects: dict[str, dict[str, Number]] = Field(
        default_factory=dict, description="effect name -> its parameters (damadics_bench/effects/library.py)")
    disturbance: Optional[DisturbanceSpec] = Field(
        None, description="what the model leaves in a record's residuals, per signal: white noise plus lines, "
                          "bands and low-pass noise, replayed (seeded by the scenario) by every noisy simulation "
                          "that names this model")
    report: Any = Field(None, description="free-form: what the calibration found")

    @field_validator("effects")
    @classmethod
    def _names(cls, effects: dict) -> dict:
        for name, params in effects.items():
            for key in (name, *params):
                if len(key) > 60:  # no effect or parameter has such a name; quoting it would flood the message
                    raise fail(f"must name an effect or a parameter, got {describe(key)}")
        return effects

    @field_validator("base")
    @classmethod
    def _registered(cls, value: str) -> str:
        if len(value) > 100:
            raise fail(f"must be a registered model id, got {describe(value)}")
        return value


@dataclass(frozen=True)
class CalibratedModel:
    id: str
    base: str
    effects: dict[str, dict[str, float]] = field(default_factory=dict)
    disturbance: Disturbance | None = None

    def params(self) -> ActuatorParams:
        return with_effects(get_model(self.base), self.effects)

    def to_dict(self) -> dict:
        doc = {"kind": MODEL_KIND, "id": self.id, "base": self.base,
               "effects": {k: dict(v) for k, v in self.effects.items()}}
        if self.disturbance is not None:
            doc["disturbance"] = self.disturbance.to_dict()
        return doc


def load_model_file(path: str | Path) -> CalibratedModel:
    """Read and check a calibrated model file: its format, then every effect name and parameter bound."""
    path = Path(path)
    doc = read_yaml_file(path, what="model file", error=ModelError)
    try:
        checked = ModelFile.model_validate(doc)
    except ValidationError as exc:
        raise ModelError(format_errors(exc, str(path), ModelFile, what="model file")) from None
    model = CalibratedModel(id=checked.id or path.stem, base=checked.base, effects=checked.effects,
                            disturbance=None if checked.disturbance is None
                            else Disturbance.from_spec(checked.disturbance))
    try:
        model.params()
    except ModelError as exc:
        raise ModelError(f"model file {path}: {exc}") from None
    return model


def model_json_schema() -> dict:
    """JSON Schema of the calibrated model file format."""
    return json_schema(ModelFile, "damadics-bench calibrated model")


def write_model_file(model: CalibratedModel, path: str | Path, *, description: str = "") -> Path:
    doc = model.to_dict()
    if description:
        doc["description"] = description
    return atomic_write_text(Path(path), yaml.safe_dump(doc, sort_keys=False))
