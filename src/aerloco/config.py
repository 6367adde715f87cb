"""Nested frozen dataclass configs: `--set key=value` overrides, dict/YAML round trips, one error type.

Keys are dotted paths (`ppo.learning_rate`, `env.commands.lin_vel_x_mps`, `reward.weights.energy_adaptive`);
values are parsed as YAML (`1e-3`, `[0, 2.5]`, `true`) and checked against the field's type.
"""

from __future__ import annotations

import copy
import dataclasses
import types
import typing
from typing import Any

import yaml


class ConfigError(ValueError):
    """A bad key or value; the message is one line naming it and what is allowed."""


def to_dict(cfg: Any) -> Any:
    """Plain dict/list/scalar tree of a dataclass config (tuples become lists)."""
    if dataclasses.is_dataclass(cfg):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, dict):
        return {k: to_dict(v) for k, v in cfg.items()}
    if isinstance(cfg, tuple | list):
        return [to_dict(v) for v in cfg]
    return cfg


def from_dict(cls: type, data: dict, path: str = "") -> Any:
    """Rebuilds a dataclass of type `cls` from `to_dict` output, checking every value."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown config key(s) {[path + k for k in unknown]}; valid: {sorted(names)}")
    kwargs = {k: _coerce(hints[k], v, path + k) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{path.rstrip('.') or cls.__name__}: {err}") from None


def valid_keys(cfg: Any, prefix: str = "") -> list[str]:
    """Every dotted key `--set` accepts for `cfg` (dict fields list their current entries)."""
    keys = []
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            keys += valid_keys(value, f"{prefix}{f.name}.")
        elif isinstance(value, dict):
            keys += [f"{prefix}{f.name}.{k}" for k in value]
        else:
            keys.append(prefix + f.name)
    return keys


def apply_overrides(cfg: Any, overrides: list[str]) -> Any:
    """A copy of `cfg` with each `key=value` applied, in order, then checked as a whole.

    Keys and types are checked as each override is applied; the dataclasses' own checks run once, after
    the last, because some relate two fields (`slow_forward_min_mps < slow_forward_max_mps`) and the
    order of the overrides must not decide whether a valid pair passes.
    """
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"override {item!r} is not key=value")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ConfigError(f"value of {key!r} is not valid YAML: {raw!r}") from None
        cfg = _set(cfg, key.split("."), value, key, cfg)
    if overrides:
        _check(cfg, "", overrides)
    return cfg


def _check(node: Any, path: str, overrides: list[str]) -> None:
    """Runs every `__post_init__` of `node`'s tree, innermost first, naming the overrides under a failure."""
    for f in dataclasses.fields(node):
        child = getattr(node, f.name)
        if dataclasses.is_dataclass(child):
            _check(child, f"{path}{f.name}.", overrides)
    post_init = getattr(node, "__post_init__", None)
    if post_init is None:
        return
    try:
        post_init()
    except (TypeError, ValueError) as err:
        named = [item for item in overrides if item.startswith(path)]
        raise ConfigError(f"{', '.join(named)}: {err}") from None


def _set(node: Any, parts: list[str], value: Any, key: str, root: Any) -> Any:
    name, rest = parts[0], parts[1:]
    if isinstance(node, dict):
        if rest:
            raise ConfigError(f"unknown config key {key!r}; valid keys: {', '.join(valid_keys(root))}")
        return {**node, name: _coerce(float, value, key)}
    fields = {f.name for f in dataclasses.fields(node)} if dataclasses.is_dataclass(node) else set()
    if name not in fields:
        raise ConfigError(f"unknown config key {key!r}; valid keys: {', '.join(valid_keys(root))}")
    current = getattr(node, name)
    if rest:
        if not (dataclasses.is_dataclass(current) or isinstance(current, dict)):
            raise ConfigError(f"unknown config key {key!r}; valid keys: {', '.join(valid_keys(root))}")
        new = _set(current, rest, value, key, root)
    else:
        new = _coerce(typing.get_type_hints(type(node))[name], value, key)
    # A copy without `__post_init__`: the whole config is checked once, after the last override.
    out = copy.copy(node)
    object.__setattr__(out, name, new)
    return out


def _coerce(hint: Any, value: Any, key: str) -> Any:
    """`value` converted to the type `hint`, or a ConfigError naming the key and the expected type."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(f"{key} must be a mapping, got {value!r}")
        return from_dict(hint, value, key + ".")
    if origin is tuple:
        if not isinstance(value, list | tuple) or (args[-1] is not Ellipsis and len(value) != len(args)):
            raise ConfigError(f"{key} must be a list of {len(args)} values, got {value!r}")
        inner = [args[0]] * len(value) if args[-1] is Ellipsis else list(args)
        return tuple(_coerce(h, v, key) for h, v in zip(inner, value, strict=True))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{key} must be a mapping, got {value!r}")
        return {str(k): _coerce(args[1], v, f"{key}.{k}") for k, v in value.items()}
    if origin in (typing.Union, types.UnionType):
        for option in args:
            try:
                return _coerce(option, value, key)
            except ConfigError:
                continue
        raise ConfigError(f"{key} must be one of {args}, got {value!r}")
    return _scalar(hint, value, key)


def _scalar(hint: Any, value: Any, key: str) -> Any:
    if hint is type(None):
        if value is None:
            return None
    elif hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):  # YAML 1.1 reads `1e-3` (no dot) as a string
            try:
                return float(value)
            except ValueError:
                pass
    elif hint is str:
        if isinstance(value, str):
            return value
    else:
        return value
    raise ConfigError(f"{key} must be {getattr(hint, '__name__', hint)}, got {value!r}")
