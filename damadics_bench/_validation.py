"""One way to turn pydantic's validation errors into messages: one line per problem, naming the file, the field
path, what was expected and what was found, unknown keys first and with a did-you-mean. Every file format of the
package (scenarios, sweeps, calibrated model files, column maps) is a pydantic model whose errors are rendered
here."""

from __future__ import annotations

import re
import reprlib
import types
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import AllowInfNan, BaseModel, Strict, Tag, ValidationError
from pydantic_core import PydanticCustomError

from .errors import did_you_mean

#: A key shown as it is in a message; any other is quoted, so that a message stays on one line.
_PLAIN_KEY = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")

#: A finite number in a file: ints are accepted and stored as float; strings and booleans are refused.
Number = Annotated[float, Strict(), AllowInfNan(False)]


def json_schema(model: type[BaseModel], title: str) -> dict:
    """The JSON Schema (draft 2020-12) of a file format, for editors (``damadics schema``)."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **model.model_json_schema(), "title": title}


def number(x: float) -> str:
    """A number as people write it: 1725 rather than 1725.0."""
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    if isinstance(x, int) and x.bit_length() > 128:
        return f"an integer of {_digits(x)} digits"
    return repr(x)


#: A bounded ``repr`` for messages: a few items per level, a few levels, so that quoting a value costs little however
#: large it is (an expanded YAML alias can be millions of items).
class _ShortRepr(reprlib.Repr):
    def repr_int(self, x, level):  # repr() of an integer of thousands of digits is slow, or refused
        return f"<{_digits(x)} digits>" if x.bit_length() > 128 else super().repr_int(x, level)


def _digits(x: int) -> str:
    return f"about {int(x.bit_length() * 0.30103) + 1}"  # log10(2) digits per bit


_SHORT = _ShortRepr()
_SHORT.maxlevel, _SHORT.maxdict, _SHORT.maxlist, _SHORT.maxtuple, _SHORT.maxset = 3, 4, 6, 6, 6
_SHORT.maxstring = _SHORT.maxother = _SHORT.maxlong = 40
#: Most characters a message quotes of a found value.
MAX_QUOTE = 60
#: Most problems a message lists, one per line (the rest are counted).
MAX_LINES = 20


def short_repr(value: Any, limit: int = MAX_QUOTE) -> str:
    """``repr(value)``, abbreviated to at most ``limit`` characters at a cost independent of the value's size."""
    text = _SHORT.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe(value: Any) -> str:
    """Short description of a found value for an error message (bounded in length and in the work it takes)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return number(value)
    if isinstance(value, str):
        return f"the string {value!r}" if len(value) <= 40 else f"the string {value[:37] + '...'!r}"
    if isinstance(value, dict):
        text = _SHORT.repr(value)
        if len(text) <= 50 and "..." not in text:
            return f"the mapping {text}"
        keys = ", ".join(k if _PLAIN_KEY.fullmatch(k) else short_repr(k, 20) for k in map(str, list(value)[:8]))
        return f"a mapping with keys {keys}" + (f" and {len(value) - 8} more" if len(value) > 8 else "")
    if isinstance(value, (list, tuple)):
        text = _SHORT.repr(list(value[:8]))
        return f"the list {text}" if len(value) <= 8 and len(text) <= 50 and "..." not in text else \
            f"a list of {len(value)} item{'s' * (len(value) != 1)}"
    return f"a {type(value).__name__}"


def fail(msg: str, *field: str | int) -> PydanticCustomError:
    """An error for a validator to raise; ``field`` extends the error's location (e.g. the checked sub-field)."""
    return PydanticCustomError("damadics", "{msg}", {"msg": msg, "field": tuple(field)})


def unknown_key(key: str) -> PydanticCustomError:
    """The error for a key that a validator finds unknown: rendered like pydantic's own, with a did-you-mean."""
    return PydanticCustomError("extra_forbidden", "unknown key", {"field": (key,)})


_EXPECTED = {
    "float_type": "must be a number",
    "float_parsing": "must be a number",
    "finite_number": "must be a finite number",
    "int_type": "must be an integer",
    "int_parsing": "must be an integer",
    "int_from_float": "must be an integer",
    "bool_type": "must be true or false",
    "bool_parsing": "must be true or false",
    "string_type": "must be a string",
    "list_type": "must be a list",
    "tuple_type": "must be a list",
    "model_type": "must be a mapping",
    "model_attributes_type": "must be a mapping",
    "dict_type": "must be a mapping",
}
_BOUNDS = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="), "less_than": ("lt", "<"),
           "less_than_equal": ("le", "<=")}  # fmt: skip


def _unwrap(tp):
    """The type under Annotated and Optional (a union of several types is returned as it is)."""
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            tp = get_args(tp)[0]
        elif origin in (Union, types.UnionType):
            options = [a for a in get_args(tp) if a is not type(None) and get_args(a)[:1] != (None,)]
            if len(options) != 1:
                return tp if options else None
            tp = options[0]
        else:
            return tp


def _tags(tp) -> dict[str, Any]:
    """The members of a tagged union (pydantic ``Tag``) by tag; empty for any other type."""
    if get_origin(tp) not in (Union, types.UnionType):
        return {}
    return {m.tag: get_args(option)[0] for option in get_args(tp) if get_origin(option) is Annotated
            for m in get_args(option)[1:] if isinstance(m, Tag)}


def _allowed_keys(root: type[BaseModel], loc: tuple) -> list[str]:
    """Field names of the model found at ``loc`` (walking from ``root``), for did-you-mean hints."""
    tp = root
    for part in loc:
        tp = _unwrap(tp)
        if isinstance(part, str) and part in _tags(tp):
            tp = _tags(tp)[part]
        elif isinstance(tp, type) and issubclass(tp, BaseModel) and isinstance(part, str) and part in tp.model_fields:
            tp = tp.model_fields[part].annotation
        elif get_origin(tp) in (list, tuple) and isinstance(part, int):
            tp = get_args(tp)[0]
        else:
            return []
    tp = _unwrap(tp)
    if _tags(tp):  # a mapping named by its kind: the keys are the tags
        return list(_tags(tp))
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [field.alias or name for name, field in tp.model_fields.items()]
    return []


def _shown(loc: tuple) -> tuple:
    """The location as the file reads: a tagged union puts its tag in the location, and the tag of a one-key
    mapping named by its kind (``{sine: {...}}``) is the key that follows it, so it is shown once."""
    out: list = []
    for part in loc:
        if not (out and isinstance(part, str) and part == out[-1]):
            out.append(part)
    return tuple(out)


def _path(loc) -> str:
    text = ""
    for part in loc:
        if not isinstance(part, int):
            text_part = str(part)
            if not _PLAIN_KEY.fullmatch(text_part):  # spaces, line breaks or nothing at all: quoted on one line
                part = short_repr(text_part, 40)
            elif len(text_part) > 40:  # a key of any length in a file
                part = text_part[:37] + "..."
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _message(err: dict, root: type[BaseModel]) -> tuple[tuple, str]:
    """(location, message) of one pydantic error."""
    kind, ctx, found = err["type"], err.get("ctx") or {}, err.get("input")
    loc = tuple(err["loc"]) + tuple(ctx.get("field", ()))
    if kind == "damadics":
        return loc, ctx["msg"]
    if kind == "missing":
        return loc, "is required"
    if kind == "extra_forbidden":
        allowed = _allowed_keys(root, loc[:-1])
        hint = did_you_mean(loc[-1], allowed, quoted=True) if len(str(loc[-1])) <= 40 else ""
        if hint:
            return loc, "unknown key" + hint
        return loc, "unknown key" + (f"; expected one of: {', '.join(allowed)}" if allowed else "")
    if kind in _EXPECTED:
        return loc, f"{_EXPECTED[kind]}, got {describe(found)}"
    if kind in _BOUNDS:
        key, op = _BOUNDS[kind]
        return loc, f"must be {op} {number(ctx[key])}, got {describe(found)}"
    if kind == "too_short":
        return loc, f"must have at least {ctx['min_length']} item(s), got {ctx.get('actual_length', 0)}"
    if kind == "too_long":
        return loc, f"must have at most {ctx['max_length']} item(s), got {ctx.get('actual_length')}"
    if kind == "literal_error":
        return loc, f"must be {ctx['expected']}, got {describe(found)}"
    if kind == "string_pattern_mismatch":
        return loc, f"must match the pattern {ctx['pattern']}, got {describe(found)}"
    return loc, f"{err['msg']} (got {describe(found)})"


def format_errors(exc: ValidationError, source: str, root: type[BaseModel], what: str = "scenario") -> str:
    """One line per problem of ``exc`` (from validating ``root``), each beginning ``{what} {source}:``; unknown keys
    first (a misspelt key often explains the other errors)."""
    errors = exc.errors(include_url=False)
    errors.sort(key=lambda e: e["type"] != "extra_forbidden")
    lines: list[str] = []
    for err in errors:
        loc, msg = _message(err, root)
        path = _path(_shown(loc))
        sep = " " if msg.startswith(("must ", "is ")) else ": "
        line = f"{what} {source}: {path}{sep}{msg}" if path else f"{what} {source}: {msg}"
        if line not in lines:
            lines.append(line)
    if len(lines) > MAX_LINES:
        lines = lines[:MAX_LINES] + [f"{what} {source}: ... and {len(lines) - MAX_LINES} more problem(s)"]
    return "\n".join(lines)
