"""Reading the package's YAML files (scenarios, model files, column maps, sweeps) with one loader and one set of
messages.

PyYAML follows YAML 1.1, where ``3.5e6`` and ``1e-3`` are strings. :class:`YamlLoader` is a safe loader that reads
them (and ``.5``, ``1.``, ``-2.5E+3``) as floats, and rejects duplicate mapping keys instead of keeping the last
one silently.

A small file must not cost a lot to read. Before anything is built, one pass over the parser's events measures the
document as it would be with every alias expanded: more than :data:`MAX_NODES` values, or collections nested deeper
than :data:`MAX_DEPTH`, are refused with one message (an "alias bomb" of a few hundred bytes expands to billions of
values, and deep nesting would exhaust Python's recursion limit). Only regular files are read: a FIFO or a device
would block or never end.
"""

from __future__ import annotations

import errno
import os
import re
import stat
from pathlib import Path

import yaml

from .errors import DamadicsError, ScenarioError

#: Most values (scalars and collections, aliases counted at their expanded size) a document may hold.
MAX_NODES = 1_000_000
#: Deepest nesting of mappings and lists a document may have (a scenario needs fewer than 10 levels).
MAX_DEPTH = 64

_FLOAT_TAG = "tag:yaml.org,2002:float"
_FLOAT = re.compile(
    r"""^(?:
        [-+]?[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?     # 1.5  1.  1.5e6
      | [-+]?[0-9][0-9_]*[eE][-+]?[0-9]+                  # 1e6  1e-3
      | [-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?           # .5   .5e3
      | [-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*       # 1:30.5 (YAML 1.1 base 60)
      | [-+]?\.(?:inf|Inf|INF)
      | \.(?:nan|NaN|NAN)
    )$""",
    re.VERBOSE,
)


class YamlLoader(yaml.SafeLoader):
    """Safe YAML loader with decimal exponents as floats and duplicate keys as errors."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # unhashable key; the base class reports it
                    continue
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark, f"found duplicate key {key!r}",
                        key_node.start_mark,
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


YamlLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != _FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
YamlLoader.add_implicit_resolver(_FLOAT_TAG, _FLOAT, list("-+0123456789."))


def _check_size(text: str, source: str, what: str, error) -> None:
    """Refuse a document whose expanded size or nesting exceeds :data:`MAX_NODES` or :data:`MAX_DEPTH`, from the
    parser's events alone (linear in the text: an alias adds the size recorded for its anchor)."""
    sizes: dict[str, tuple[int, int]] = {}  # anchor -> (values, depth) of what it names
    open_: list[list] = []  # per open collection: [anchor, values in it (itself included), depth of its children]
    total = 0

    def grow(count: int, depth: int) -> None:
        """Account for ``count`` values nested ``depth`` levels deep at the current position."""
        nonlocal total
        total += count
        if total > MAX_NODES:
            raise error(f"{what} {source}: the document holds more than {MAX_NODES:,} values once its aliases "
                        "are expanded; refusing to read it")
        if len(open_) + depth > MAX_DEPTH:
            raise error(f"{what} {source}: mappings and lists are nested more than {MAX_DEPTH} levels deep")

    def close(count: int, depth: int) -> None:
        if open_:
            open_[-1][1] += count
            open_[-1][2] = max(open_[-1][2], depth)

    for event in yaml.parse(text, Loader=YamlLoader):
        if isinstance(event, (yaml.AliasEvent, yaml.ScalarEvent)):
            count, depth = sizes.get(event.anchor, (1, 0)) if isinstance(event, yaml.AliasEvent) else (1, 0)
            if isinstance(event, yaml.ScalarEvent) and event.anchor:
                sizes[event.anchor] = (1, 0)
            grow(count, depth)
            close(count, depth)
        elif isinstance(event, yaml.CollectionStartEvent):
            grow(1, 1)
            open_.append([event.anchor, 1, 0])
        elif isinstance(event, yaml.CollectionEndEvent):
            anchor, count, depth = open_.pop()
            if anchor:
                sizes[anchor] = (count, depth + 1)
            close(count, depth + 1)


def parse_yaml(text: str, source: str = "<scenario>", *, what: str = "scenario", error=ScenarioError):
    """Parse YAML text with :class:`YamlLoader`; syntax errors name the source, line and column; a document larger
    than :data:`MAX_NODES` values (aliases expanded) or deeper than :data:`MAX_DEPTH` is refused.

    ``what`` names the kind of file in messages and ``error`` is the exception raised (a DamadicsError class)."""
    try:
        _check_size(text, source, what, error)
        return yaml.load(text, Loader=YamlLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = "; ".join(p for p in (exc.problem, exc.context) if p)
        raise error(f"{what} {source}: invalid YAML{where}: {problem}") from None
    except yaml.YAMLError as exc:
        raise error(f"{what} {source}: invalid YAML: {exc}") from None
    except DamadicsError:
        raise
    except Exception as exc:  # noqa: BLE001 - a scalar the constructors cannot build: 2001-13-45, an integer of
        # 5000 digits, an empty "!!float" (IndexError), "!!bool x" (KeyError)
        raise error(f"{what} {source}: invalid YAML: a value cannot be read ({type(exc).__name__}: "
                    f"{str(exc)[:120]})") from None


def read_yaml_file(path, *, what: str = "scenario", error=ScenarioError):
    """Read and parse a YAML file of the package (scenario, model file, column map) with one set of messages."""
    source = str(path)
    return parse_yaml(read_text_file(path, what=what, error=error), source, what=what, error=error)


def read_text_file(path, *, what: str = "scenario", error=ScenarioError) -> str:
    """The UTF-8 text of a regular file; a missing, unreadable, binary or special file (FIFO, device, folder) is
    one message naming it."""
    source = str(path)
    try:
        mode = Path(path).stat().st_mode
    except FileNotFoundError:
        if os.path.islink(path):  # the words of _files.link_problem, which this layer cannot import
            raise error(f"{what} {source}: is a symbolic link to {os.readlink(path)}, which does not exist") \
                from None
        raise error(f"{what} {source}: file not found") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise error(f"{what} {source}: goes through a loop of symbolic links") from None
        raise error(f"{what} {source}: cannot read file: {exc.strerror or exc}") from None
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file (a FIFO, socket or device)"
        raise error(f"{what} {source}: {kind}; expected a YAML file")
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise error(f"{what} {source}: cannot read file: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {source}: not a text file (byte {exc.start} is not UTF-8); expected a YAML file") \
            from None
