"""Reading the package's YAML files (scenarios, model files, column maps, sweeps) with one loader and one set of
messages.

PyYAML follows YAML 1.1, where ``3.5e6`` and ``1e-3`` are strings. :class:`YamlLoader` is a safe loader that reads
them (and ``.5``, ``1.``, ``-2.5E+3``) as floats, and rejects duplicate mapping keys instead of keeping the last
one silently.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from .errors import ScenarioError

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


def parse_yaml(text: str, source: str = "<scenario>", *, what: str = "scenario", error=ScenarioError):
    """Parse YAML text with :class:`YamlLoader`; syntax errors name the source, line and column.

    ``what`` names the kind of file in messages and ``error`` is the exception raised (a DamadicsError class)."""
    try:
        return yaml.load(text, Loader=YamlLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = "; ".join(p for p in (exc.problem, exc.context) if p)
        raise error(f"{what} {source}: invalid YAML{where}: {problem}") from None
    except yaml.YAMLError as exc:
        raise error(f"{what} {source}: invalid YAML: {exc}") from None


def read_yaml_file(path, *, what: str = "scenario", error=ScenarioError):
    """Read and parse a YAML file of the package (scenario, model file, column map) with one set of messages."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{what} {source}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{what} {source}: cannot read file: {exc}") from None
    return parse_yaml(text, source, what=what, error=error)
