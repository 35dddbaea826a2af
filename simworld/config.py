"""Strict configuration models and the one way to turn a validation failure into a sentence.

Every YAML the project reads (scenarios, training configs, experiments) is a tree of
`StrictModel`s: unknown keys, wrong types, out-of-range values and unknown choices are refused
at load with `ConfigError`, whose message is one sentence naming the file, the dotted key and
what was expected. Command-line entry points print that sentence and exit 2, no traceback.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError


class ConfigError(ValueError):
    """Bad user input: the message is one sentence meant for the user."""


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True,
                              protected_namespaces=())


M = TypeVar("M", bound=StrictModel)


def _describe(err: dict) -> str:
    key = ".".join(str(p) for p in err.get("loc", ())) or "(top level)"
    kind = err.get("type", "")
    ctx = err.get("ctx") or {}
    got = err.get("input")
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


def load_yaml(path: str | Path) -> Any:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file.")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}.") from None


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
