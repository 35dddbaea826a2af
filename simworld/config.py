"""Strict configuration models and the one way to turn a validation failure into a sentence.

Every YAML the project reads (scenarios, training configs, experiments) is a tree of
`StrictModel`s: unknown keys, wrong types, out-of-range values and unknown choices are refused
at load with `ConfigError`, whose message is one sentence naming the file, the dotted key and
what was expected. Command-line entry points print that sentence and exit 2, no traceback.
"""

from __future__ import annotations

import copy
import errno
import math
import os
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator
from pydantic_core import PydanticCustomError


class ConfigError(ValueError):
    """Bad user input: the message is one sentence meant for the user."""


def _number_kind(annotation) -> str | None:
    """'int' or 'float' for a field typed int / float (optionally `| None`), else None."""
    if annotation is bool:
        return None
    if annotation in (int, float):
        return annotation.__name__
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        kinds = {_number_kind(a) for a in typing.get_args(annotation) if a is not type(None)}
        return kinds.pop() if len(kinds) == 1 and None not in kinds else None
    return None


def _element_kind(annotation) -> str | None:
    """The number kind of a tuple / list field's items (tuple[int, int], list[float])."""
    if typing.get_origin(annotation) in (tuple, list):
        kinds = {_number_kind(a) for a in typing.get_args(annotation) if a is not Ellipsis}
        return kinds.pop() if len(kinds) == 1 else None
    return None


def _number_problem(value, kind: str) -> str | None:
    """Why `value` is not a number of `kind` as written in YAML (pydantic's lax mode would
    coerce true to 1 and "6" to 6, and lets inf pass a `gt=0` bound)."""
    if isinstance(value, bool):
        return f"expected {'an integer' if kind == 'int' else 'a number'}, not a boolean"
    if isinstance(value, str):
        return f"expected {'an integer' if kind == 'int' else 'a number'}, not the string " \
               f"{value!r}"
    if isinstance(value, float) and not math.isfinite(value):
        return "expected a finite number"
    return None


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True,
                              protected_namespaces=())

    @model_validator(mode="before")
    @classmethod
    def _numbers_as_written(cls, data):
        if not isinstance(data, dict):
            return data
        for name, field in cls.model_fields.items():
            if name not in data or data[name] is None:
                continue
            value, kind = data[name], _number_kind(field.annotation)
            if kind is not None:
                items = [value]
            elif (kind := _element_kind(field.annotation)) is not None \
                    and isinstance(value, (list, tuple)):
                items = list(value)
            else:
                continue
            for item in items:
                problem = _number_problem(item, kind)
                if problem:
                    raise PydanticCustomError("number_as_written", "{problem}",
                                              {"field": name, "problem": problem, "got": value})
        return data


M = TypeVar("M", bound=StrictModel)


def _describe(err: dict) -> str:
    key = ".".join(str(p) for p in err.get("loc", ())) or "(top level)"
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    got = err.get("input")
    if kind == "number_as_written":   # StrictModel's check names the field in ctx
        key = ".".join(str(p) for p in (*err.get("loc", ()), ctx["field"]))
        return f"'{key}' is {ctx['got']!r}: {ctx['problem']}"
    if kind == "extra_forbidden":
        return f"unknown key '{key}'"
    if kind == "missing":
        return f"missing key '{key}'"
    if kind in ("literal_error", "enum"):
        return f"'{key}' is {got!r}, expected one of {ctx.get('expected', '?')}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        bound = {"greater_than": "> ", "greater_than_equal": ">= ", "less_than": "< ",
                 "less_than_equal": "<= "}[kind]
        limit = ctx.get("gt", ctx.get("ge", ctx.get("lt", ctx.get("le"))))
        return f"'{key}' is {got!r}, expected a value {bound}{limit}"
    msg = err.get("msg", "invalid value")
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    msg = msg[0].lower() + msg[1:] if msg else msg
    if kind == "value_error" or isinstance(got, (dict, list)):
        # a model-level check: its message already names the keys involved
        return msg if not err.get("loc") else f"'{key}': {msg}"
    return f"'{key}' is {got!r}: {msg}"


def validate(model: type[M], data: Any, source: str) -> M:
    """Validate `data` against `model`; raise ConfigError with one sentence on failure."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of keys at the top level, "
                          f"got {type(data).__name__}.")
    try:
        return model.model_validate(data)
    except ValidationError as e:
        errors = e.errors(include_url=False)
        first = _describe(errors[0])
        more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" \
            if len(errors) > 1 else ""
        raise ConfigError(f"{source}: {first}{more}.") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key written twice in one mapping (YAML keeps the last one
    silently, so a duplicated setting would quietly override the first)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            # merge keys ('<<: *anchor') may be overridden by explicit keys, as YAML intends
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag.endswith(":merge"):
                continue
            key = key_node.value
            if key in seen:
                raise ConfigError(f"{self.name}: key '{key}' appears twice in one mapping "
                                  f"(line {key_node.start_mark.line + 1}).")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_yaml(path: str | Path) -> Any:
    """The YAML document at `path` (plain data: mappings, lists, scalars). Missing files,
    non-UTF-8 bytes, syntax errors and duplicated keys are one ConfigError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file.")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a YAML text file (its bytes are not UTF-8).") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot be read ({e.strerror}).") from None
    loader = _UniqueKeyLoader(text)
    loader.name = str(path)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}.") from None
    finally:
        loader.dispose()


def apply_overrides(data: dict, overrides: dict, source: str) -> dict:
    """A copy of the mapping `data` with {dotted.key: value} overrides set (missing parents are
    created); a key that runs through a non-mapping value is a ConfigError naming it."""
    data = copy.deepcopy(data)
    for dotted, value in overrides.items():
        node = data
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{source}: override '{dotted}' goes through '{p}', which is "
                                  f"not a mapping.")
        node[leaf] = value
    return data


def load_config(model: type[M], path: str | Path, overrides: dict | None = None) -> M:
    """Read a YAML file into `model`; `overrides` ({dotted.key: value}) are applied first."""
    data = load_yaml(path)
    if isinstance(data, dict) and overrides:
        data = apply_overrides(data, overrides, str(path))
    return validate(model, data, str(path))


def os_error_sentence(e: OSError, resume_hint: str) -> str:
    """One sentence for an operating-system failure (disk full, permissions, a file where a
    folder is expected) that names the file; `resume_hint` says how to continue."""
    where = e.filename if e.filename is not None else "a file"
    what = {errno.ENOSPC: "no space left on the device", errno.EDQUOT: "disk quota exceeded",
            errno.EROFS: "read-only file system", errno.EACCES: "permission denied",
            errno.ENOTDIR: "a path above it is not a folder"}.get(e.errno, e.strerror or str(e))
    return f"{where}: {what}; {resume_hint}"


def check_out_dir(path: str | Path, flag: str = "--out") -> Path:
    """Refuse an output folder that cannot be made: it exists as a file, a path above it is a
    file, or the nearest existing folder above it is not writable. Returns the Path."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{flag} {path}: exists and is not a folder; choose a folder.")
    above = path
    while not above.exists() and above != above.parent:
        above = above.parent
    if not above.is_dir():
        raise ConfigError(f"{flag} {path}: {above} is a file, so no folder can be made below it.")
    if not os.access(above, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {path}: the folder {above} is not writable.")
    return path


def check_out_file(path: str | Path, flag: str = "--out") -> Path:
    """Refuse an output file path whose folder cannot be made (see check_out_dir) or that
    names an existing folder. Returns the Path."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder; name a file.")
    check_out_dir(path.parent, flag)
    return path
