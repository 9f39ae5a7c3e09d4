"""What the evaluation knows of a detector it has not imported (found in a worker, see :mod:`.finding`)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from .._text import jsonable
from ..detect.base import declared_names, isolates
from ..detect.discover import DetectorSource


@dataclass(frozen=True)
class DetectorFacts:
    """What the evaluation knows of a detector it has not imported: enough to report it and check its output.
    ``output`` is what it printed while it was found (imported and built), for the fit's log."""

    class_name: str
    parameters: dict
    diagnoses: dict = field(default_factory=dict)
    preload: tuple[str, ...] = ()
    output: bytes = b""
    output_bytes: int = 0

    @classmethod
    def of(cls, detector) -> "DetectorFacts":
        """The facts of a detector object (one built in this process, or facts already)."""
        if isinstance(detector, DetectorFacts):
            return detector
        diagnoses = {str(k): sorted(map(str, v)) for k, v in (type(detector).diagnoses or {}).items()}
        return cls(type(detector).__name__, jsonable(detector.get_params()), diagnoses,
                   tuple(str(m) for m in getattr(type(detector), "preload", ()) or ()))

    def get_params(self) -> dict:
        return dict(self.parameters)

    @property
    def declared(self) -> tuple[str, ...]:
        return declared_names(self)

    @property
    def isolates(self) -> bool:
        return isolates(self)


def facts_json(source: DetectorSource, detector) -> bytes:
    """What a worker that found ``detector`` at ``source`` sends back (JSON), read by :mod:`.finding`."""
    facts = DetectorFacts.of(detector)
    return json.dumps({"source": {"kind": source.kind, "location": source.location, "name": source.name},
                       "class_name": facts.class_name, "parameters": facts.parameters,
                       "diagnoses": facts.diagnoses, "preload": list(facts.preload)}).encode()
