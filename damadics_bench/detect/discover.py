"""Finding the user's detector: in a Python file, or registered by an installed package under an entry point.

In a file, the detector is looked up in this order:

1. the name given explicitly (``--detector NAME``);
2. the module-level ``__detector__``: the name of a Detector subclass or instance in the file (or the object);
3. the module-level ``detector``: a Detector instance or subclass;
4. the single public (not ``_``-prefixed) Detector subclass defined in the file itself (imported ones do not count).

A class is instantiated with its default parameters. An installed package registers a detector (a class or an
instance) in the entry-point group :data:`ENTRY_POINT_GROUP`; ``damadics evaluate NAME`` then finds it by name.
Every way of failing raises :class:`~damadics_bench.errors.DetectorError` with its own message.
"""

from __future__ import annotations

import copy
import hashlib
import importlib.metadata
import importlib.util
import os
import re
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

from .._files import missing
from ..errors import DetectorError, did_you_mean
from .base import Detector, check_declaration

ENTRY_POINT_GROUP = "damadics_bench.detectors"
CONVENTIONAL_NAME = "detector"
NAME_ATTRIBUTE = "__detector__"
#: Start of the module names detector files are imported under.
USER_MODULE_PREFIX = "_damadics_user_"


@dataclass(frozen=True)
class DetectorSource:
    """Where a detector comes from: enough for a worker process to load the same one again.

    ``kind`` is ``"file"`` (``location`` is the resolved path), ``"entry_point"`` (``location`` is its name) or
    ``"module"`` (``location`` is an importable module, as for a detector object of an installed package);
    ``name`` is the attribute chosen in the file or module (None for an entry point); ``params`` overrides
    parameters.
    """

    kind: str
    location: str
    name: str | None = None
    params: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        if self.kind == "entry_point":
            return f"{self.location} (entry point)"
        if self.kind == "module":
            return f"{self.location}.{self.name}"
        return f"{self.location}:{self.name}" if self.name else self.location

    @property
    def module_name(self) -> str | None:
        """Name the file is imported under (stable for a path, so pickles made in one process load in another)."""
        if self.kind != "file":
            return None
        return _module_name(Path(self.location))

    def import_module(self) -> ModuleType | None:
        """Import the file (once per process), so that classes defined in it can be unpickled."""
        if self.kind == "module":
            return _import_module(self.location)
        if self.kind != "file":
            return None
        return import_file(Path(self.location))

    def load(self) -> Detector:
        """A fresh, unfitted detector, with ``params`` applied."""
        if self.kind == "file":
            det = _pick_from_module(self.import_module(), Path(self.location), self.name)[1]
        elif self.kind == "module":
            obj = getattr(self.import_module(), str(self.name), None)
            if isinstance(obj, type) and issubclass(obj, Detector) and self.params:
                try:  # built from its parameters: a class may have no defaults for some (an adapter's estimator)
                    return obj(**self.params)
                except Exception as exc:  # noqa: BLE001 - user code
                    raise DetectorError(f"{self.label}: cannot create it from its parameters "
                                        f"({', '.join(self.params)}): {type(exc).__name__}: {exc}") from None
            det = _instantiate(f"{self.location}.{self.name}", self.label, obj)
        else:
            det = _from_entry_point(self.location)
        check_declaration(det)
        if self.params:
            det.set_params(**self.params)
        return det


def resolve_path_params(params: dict | None, folder: str | Path | None = None) -> dict:
    """``params`` with every relative path among its text values made absolute from ``folder`` (default: the
    working directory), since the detector runs in a worker process with a folder of its own. A text value is
    taken for a path when it names something that exists there, or holds a separator and its parent folder exists
    (``data/train-faults`` before it is generated); ``~`` is expanded. Other values stay as they are."""
    base = Path(folder) if folder is not None else Path.cwd()
    out = {}
    for key, value in (params or {}).items():
        if isinstance(value, str) and value.strip() and "\n" not in value:
            path = Path(value).expanduser()
            if value.startswith("~"):
                value = str(path)
            elif not path.is_absolute():
                candidate = base / path
                if candidate.exists() or (("/" in value or "\\" in value) and candidate.parent.is_dir()):
                    value = str(Path(os.path.abspath(candidate)))
        out[key] = value
    return out


def detector_file(target: str) -> Path | None:
    """The detector file ``target`` names, resolved (None for an entry-point name); DetectorError when it is
    missing or a folder."""
    path = Path(target).expanduser()
    if not looks_like_path(target, path):
        return None
    if not path.exists():
        raise DetectorError(f"detector file {target} {missing(path)}")
    if path.is_dir():
        raise DetectorError(f"{target} is a directory; give the Python file that defines the detector")
    return path.resolve()


def find_detector(target: str, name: str | None = None, params: dict | None = None) -> tuple[DetectorSource, Detector]:
    """Locate a detector given a file path or an entry-point name; returns its source and a fresh instance.
    Relative paths among ``params`` are made absolute from the working directory (:func:`resolve_path_params`)."""
    params = resolve_path_params(params)
    path = detector_file(target)
    if path is not None:
        module = import_file(path)
        chosen, det = _pick_from_module(module, path, name)
        source = DetectorSource("file", str(path), chosen, params)
    else:
        if name is not None:
            raise DetectorError(f"--detector {name} applies to a detector file, but {target!r} is an entry point")
        det = _from_entry_point(target)
        source = DetectorSource("entry_point", target, None, params)
    check_declaration(det)
    if params:
        det.set_params(**params)
    return source, det


def registered_detectors() -> dict[str, str]:
    """Entry points of the group :data:`ENTRY_POINT_GROUP`: name -> "module:attribute"."""
    return {ep.name: ep.value for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


# -- files ------------------------------------------------------------------------------------------------------


def looks_like_path(target: str, path: Path) -> bool:
    """Whether ``target`` names a detector file (rather than a registered detector's name)."""
    return target.endswith(".py") or "/" in target or "\\" in target or path.exists()


def _module_name(path: Path) -> str:
    stem = re.sub(r"\W", "_", path.stem) or "detector"
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    return f"{USER_MODULE_PREFIX}{stem}_{digest}"


def import_file(path: Path) -> ModuleType:
    """Import a Python file as a module (cached in ``sys.modules``); its folder goes on ``sys.path``."""
    path = Path(path).resolve()
    mod_name = _module_name(path)
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    try:
        source = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DetectorError(f"cannot read detector file {path}: {exc}") from None
    try:
        compile(source, str(path), "exec")
    except SyntaxError as exc:
        text = (exc.text or "").strip()
        shown = f": {text}" if text else ""
        raise DetectorError(f"{path}, line {exc.lineno}: syntax error ({exc.msg}){shown}") from None
    folder = str(path.parent)
    if folder not in sys.path:
        sys.path.insert(0, folder)
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException as exc:  # noqa: BLE001 - user code may raise anything, SystemExit included
        del sys.modules[mod_name]
        if isinstance(exc, KeyboardInterrupt):
            raise
        line = _user_line(exc, path)
        raise DetectorError(
            f"{path}: importing it failed{line}: {type(exc).__name__}: {exc}"
        ) from None
    return module


def _user_line(exc: BaseException, path: Path) -> str:
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if Path(f.filename) == path]
    return f" at line {frames[-1].lineno}" if frames else ""


def _pick_from_module(module: ModuleType, path: Path, name: str | None) -> tuple[str, Detector]:
    """(attribute name, fresh instance) of the detector the lookup order selects."""
    if name is not None:
        return name, _instantiate(path, name, _named(module, path, name, "--detector"))
    marker = getattr(module, NAME_ATTRIBUTE, None)
    if marker is not None:
        if isinstance(marker, str):
            return marker, _instantiate(path, marker, _named(module, path, marker, NAME_ATTRIBUTE))
        return NAME_ATTRIBUTE, _instantiate(path, NAME_ATTRIBUTE, marker)
    conventional = getattr(module, CONVENTIONAL_NAME, None)
    if conventional is not None and _is_detector(conventional):
        return CONVENTIONAL_NAME, _instantiate(path, CONVENTIONAL_NAME, conventional)
    candidates = _defined_classes(module)
    if not candidates:
        raise DetectorError(
            f"{path} defines no detector: give --detector NAME, set {NAME_ATTRIBUTE} = \"ClassName\", define a "
            f"module-level '{CONVENTIONAL_NAME}', or define one subclass of damadics_bench.detect.Detector"
        )
    if len(candidates) > 1:
        raise DetectorError(
            f"{path} defines {len(candidates)} detectors ({', '.join(candidates)}); choose one with --detector NAME"
        )
    only = candidates[0]
    return only, _instantiate(path, only, getattr(module, only))


def _named(module: ModuleType, path: Path, name: str, how: str):
    if hasattr(module, name):
        return getattr(module, name)
    choices = sorted(set(_defined_classes(module)) | {k for k, v in vars(module).items()
                                                      if isinstance(v, Detector)})
    hint = did_you_mean(name, choices, quoted=True) or did_you_mean(
        name, [k for k in vars(module) if not k.startswith("_")], quoted=True)
    listed = f"; detectors in the file: {', '.join(choices)}" if choices else ""
    raise DetectorError(f"{path} has no detector named {name!r} (from {how}){hint}{listed}")


def _is_detector(obj) -> bool:
    return isinstance(obj, Detector) or (isinstance(obj, type) and issubclass(obj, Detector) and obj is not Detector)


def _defined_classes(module: ModuleType) -> list[str]:
    return [
        k for k, v in vars(module).items()
        if isinstance(v, type) and issubclass(v, Detector) and v is not Detector
        and v.__module__ == module.__name__ and not k.startswith("_")
    ]


def _instantiate(where, name: str, obj) -> Detector:
    """A fresh detector: a copy of an instance (the module's own stays untouched), or a class built with defaults."""
    if isinstance(obj, Detector):
        try:
            return copy.deepcopy(obj)
        except Exception as exc:  # noqa: BLE001 - user objects
            raise DetectorError(f"{where}: cannot copy the detector {name!r}: {type(exc).__name__}: {exc}") from None
    if isinstance(obj, type) and issubclass(obj, Detector) and obj is not Detector:
        try:
            return obj()
        except Exception as exc:  # noqa: BLE001 - user code
            raise DetectorError(
                f"{where}: cannot create {obj.__name__}() with its default parameters: {type(exc).__name__}: {exc}"
            ) from None
    raise DetectorError(
        f"{where}: {name!r} is a {type(obj).__name__}, not a damadics_bench.detect.Detector subclass or instance"
    )


# -- entry points -------------------------------------------------------------------------------------------------


def _import_module(name: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except Exception as exc:  # noqa: BLE001 - an installed package's import
        raise DetectorError(f"module {name!r} of the detector failed to import: {type(exc).__name__}: {exc}") from None


def source_of(detector) -> DetectorSource:
    """Where a worker process finds ``detector`` (a Detector instance or subclass) again: the file its class is
    defined in (a script run as ``__main__`` included, whose top level then runs again in each worker: keep the
    work under ``if __name__ == "__main__":``), or the installed module. An instance's parameters travel with it
    (:meth:`Detector.get_params`, relative paths made absolute); its fitted state does not (the worker fits)."""
    cls = detector if isinstance(detector, type) else type(detector)
    if not (isinstance(cls, type) and issubclass(cls, Detector)):
        raise DetectorError(f"expected a Detector instance or subclass, a detector file or a registered name, got "
                            f"{type(detector).__name__}")
    params = {} if isinstance(detector, type) else resolve_path_params(detector.get_params())
    module = sys.modules.get(cls.__module__)
    file = getattr(module, "__file__", None)
    if "." in cls.__qualname__ or getattr(module, cls.__name__, None) is not cls:
        raise DetectorError(f"detector class {cls.__qualname__} is not defined at the top level of its module "
                            f"{cls.__module__}; a worker process could not find it there")
    if cls.__module__ == "__main__" or cls.__module__.startswith("_damadics_user_"):
        if not file:
            raise DetectorError(f"detector class {cls.__name__} is defined at the prompt or in a notebook, where a "
                                f"worker process cannot load it; define it in a .py file and give that file (or "
                                f"import the class from it)")
        return DetectorSource("file", str(Path(file).resolve()), cls.__name__, params)
    return DetectorSource("module", cls.__module__, cls.__name__, params)


def _from_entry_point(name: str) -> Detector:
    eps = {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}
    if name not in eps:
        hint = did_you_mean(name, list(eps), quoted=True)
        listed = ", ".join(sorted(eps)) if eps else "none"
        raise DetectorError(
            f"{name!r} is neither a detector file nor a detector registered in the entry-point group "
            f"{ENTRY_POINT_GROUP!r}{hint}; registered: {listed}"
        )
    ep = eps[name]
    try:
        obj = ep.load()
    except Exception as exc:  # noqa: BLE001 - an installed package's import
        raise DetectorError(f"entry point {name!r} ({ep.value}) failed to load: {type(exc).__name__}: {exc}") from None
    return _instantiate(f"entry point {name!r} ({ep.value})", ep.value, obj)
