"""Calibrated model files: a base model id plus effect parameters, in YAML.

```yaml
kind: damadics-model/1
id: lublin-a3-calibrated
base: dablib-1.22
effects:
  stick_slip_friction: {static_n: 420.0, coulomb_n: 300.0}
  f_sensor_gain_bias: {gain: 1.04, bias: 0.01}
```
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..errors import ModelError
from ..physics.parameters import ActuatorParams, get_model
from .._yaml import read_yaml_file
from .catalogue import with_effects

MODEL_KIND = "damadics-model/1"


@dataclass(frozen=True)
class CalibratedModel:
    id: str
    base: str
    effects: dict[str, dict[str, float]] = field(default_factory=dict)

    def params(self) -> ActuatorParams:
        return with_effects(get_model(self.base), self.effects)

    def to_dict(self) -> dict:
        return {"kind": MODEL_KIND, "id": self.id, "base": self.base,
                "effects": {k: dict(v) for k, v in self.effects.items()}}


def load_model_file(path: str | Path) -> CalibratedModel:
    path = Path(path)
    doc = read_yaml_file(path, what="model file", error=ModelError)
    if not isinstance(doc, dict) or doc.get("kind") != MODEL_KIND:
        found = doc.get("kind") if isinstance(doc, dict) else type(doc).__name__
        raise ModelError(f"model file {path}: kind must be {MODEL_KIND!r}, found {found!r}")
    unknown = sorted(set(doc) - {"kind", "id", "base", "effects", "description", "report"})
    if unknown:
        raise ModelError(f"model file {path}: unknown key {unknown[0]!r}")
    effects = doc.get("effects") or {}
    if not isinstance(effects, dict) or not all(isinstance(v, dict) for v in effects.values()):
        raise ModelError(f"model file {path}: effects must map effect names to parameter mappings")
    model = CalibratedModel(id=str(doc.get("id", path.stem)), base=str(doc.get("base", "dablib-1.22")),
                            effects={k: {n: float(x) for n, x in v.items()} for k, v in effects.items()})
    try:
        model.params()
    except ModelError as exc:
        raise ModelError(f"model file {path}: {exc}") from None
    return model


def write_model_file(model: CalibratedModel, path: str | Path, *, description: str = "") -> Path:
    doc = model.to_dict()
    if description:
        doc["description"] = description
    path = Path(path)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
