"""Versions of the shipped suites, as Gymnasium versions its environments: ``step1-v2`` names one version of the
Step I suite, and ``step1`` its latest.

A suite's version changes with anything that moves its numbers: its scenarios, the kernel revision, the fault table,
the model's parameters (the noise among them). :func:`fingerprint` digests all of these, and each current version
records its fingerprint; a test recomputes them, so that such a change cannot land without a new version (or a
fingerprint updated with a reason, for a change that provably moves no number). Run files record the version they
were rendered as (``suite`` in their metadata), results name it, and ``damadics compare`` refuses to compare results
of two versions unless asked.

Only the latest version of a suite can be rendered: an earlier one came from an earlier kernel that this package no
longer has. Its name is still known, so that it is refused with a reason instead of "no such suite".
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass

from ..errors import ScenarioError, did_you_mean
from ..faults.catalogue import FAULTS
from ..physics.parameters import get_model


@dataclass(frozen=True)
class SuiteVersion:
    """One version of a shipped suite: its number, the kernel revision it is rendered with, its fingerprint (None
    for a version this package can no longer render) and what changed in it."""

    suite: str
    version: int
    kernel_revision: int
    fingerprint: str | None
    change: str

    @property
    def name(self) -> str:
        return f"{self.suite}-v{self.version}"

    @property
    def renderable(self) -> bool:
        return self.fingerprint is not None


_V1 = "the first release (kernel revision 1)"
_V2 = "the chamber pressure from the gas law (kernel revision 2): every run's numbers moved"

#: The model's parameter set gained the wider effect library's parameters, all off (Step I and the examples
#: simulate byte-identically, as that library's tests check): new fingerprints, the same versions.
#: Every version of every shipped suite, oldest first. ``hidden`` is the hidden-fault (Step II) suite that
#: ``damadics generate --hidden`` draws; its fingerprint is that of the draw of secret seed 0 over 3600 s.
SUITE_VERSIONS: dict[str, tuple[SuiteVersion, ...]] = {
    "step1": (SuiteVersion("step1", 1, 1, None, _V1),
              SuiteVersion("step1", 2, 2, "7aa2cf2e0a20aed5169cc3f008c10416b0d53a7d300677a9e0395373455f9052",
                           _V2)),
    "nominal": (SuiteVersion("nominal", 1, 1, None, _V1),
                SuiteVersion("nominal", 2, 2, "a41d8bdd27648e3839ccdf42bfbf5bba2797773f7a3c369fa6bf097a82d8a25e",
                             _V2)),
    # example2 now names its column map instead of restating it: a new fingerprint, the same numbers (its run file
    # compared column by column with the one of the restated map: equal)
    "examples": (SuiteVersion("examples", 1, 1, None, _V1),
                 SuiteVersion("examples", 2, 2, "a8ab76455250f4c732192226f3653963c2adcdab050975b2b9ed7aa42934bc4d",
                              _V2)),
    "nominal-test": (SuiteVersion("nominal-test", 1, 2, None, "the first release (kernel revision 2)"),
                     SuiteVersion("nominal-test", 2, 2,
                                  "6df8f2471d9922320a4f3c1e8f5a684315710ede0fdb6a1c8846add9b8940f0a",
                                  "false alarms counted from 300 s (benchmark zone 300-3600 s), past the start "
                                  "from rest that v1 scored as one false alarm of every run")),
    "hidden": (SuiteVersion("hidden", 1, 1, None, _V1),
               SuiteVersion("hidden", 2, 2, None, _V2),
               SuiteVersion("hidden", 3, 2, "302a1552d11bf2e0ee4dfe288d1acbef979e667a6490de196b0790a76424a7a9",
                            "onsets spread over the run and fault-free runs among the hidden ones "
                            "(scenario.hidden_suite.HIDDEN_SUITE)")),
}
_VERSIONED = re.compile(r"^(?P<suite>[a-z0-9_-]+?)-v(?P<version>\d+)$")


def latest(suite: str) -> SuiteVersion:
    """The latest version of a shipped suite."""
    return SUITE_VERSIONS[suite][-1]


def all_names() -> list[str]:
    """Every name a shipped suite answers to: ``step1`` and ``step1-v1``, ``step1-v2``, ..."""
    return [n for suite, versions in SUITE_VERSIONS.items() for n in (suite, *(v.name for v in versions))]


def resolve(name: str) -> SuiteVersion | None:
    """The suite version ``name`` names (``step1``: the latest; ``step1-v2``: that one), None when ``name`` is no
    shipped suite's; a version that does not exist, or can no longer be rendered, is a ScenarioError."""
    if name in SUITE_VERSIONS:
        return latest(name)
    m = _VERSIONED.match(name)
    if m is None or m["suite"] not in SUITE_VERSIONS:
        return None
    versions = {v.version: v for v in SUITE_VERSIONS[m["suite"]]}
    current = latest(m["suite"])
    found = versions.get(int(m["version"]))
    if found is None:
        raise ScenarioError(f"suite {name!r}: no such version; {m['suite']} has "
                            f"{', '.join(v.name for v in SUITE_VERSIONS[m['suite']])} ({m['suite']} is "
                            f"{current.name})")
    if not found.renderable:
        raise ScenarioError(f"suite {name!r} was rendered by kernel revision {found.kernel_revision}, which this "
                            f"package no longer has; it renders {current.name} ({m['suite']}: "
                            f"{current.change}). Results of {found.name} and {current.name} differ for that reason "
                            f"alone: compare them only with --across-versions")
    return found


def suggestion(name: str) -> str:
    return did_you_mean(name, all_names())


def fingerprint(scenarios) -> str:
    """sha256 (hex) of what sets a suite's numbers: the kernel revision, the fault table (limits, direction), the
    parameters of every model the scenarios name, and each scenario's content hash (in id order; a measured input
    file counts by its sha256)."""
    from ..simulate.driver import KERNEL_REVISION

    models = sorted({sc.model for sc in scenarios if sc.model_path is None})
    doc = {
        "kernel_revision": KERNEL_REVISION,
        "faults": [[f.number, list(f.limits), f.direction] for f in FAULTS],
        "models": {m: repr(get_model(m)) for m in models},
        "scenarios": [[sc.id, sc.content_hash()] for sc in sorted(scenarios, key=lambda sc: sc.id)],
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()
