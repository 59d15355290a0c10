"""Typed configuration: dataclass defaults in code, a TOML file, then dotted `--set` overrides.

    cfg = resolve(TeacherConfig, config_file="exp.toml", overrides=["ppo.learning_rate=3e-4"])
    cfg = build(TeacherConfig, stored, "runs/x/config.json")   # from a stored to_dict() form

Unknown keys are errors that suggest the closest valid key; values are checked against the
field's type. `to_dict(cfg)` is what manifests store.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from grit_cli.errors import GritError

T = TypeVar("T")


def to_dict(cfg: Any) -> dict[str, Any]:
    """A config dataclass as plain, JSON-serializable data."""

    def conv(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple | list):
            return [conv(x) for x in v]
        if isinstance(v, Path):
            return str(v)
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        return v

    return conv(cfg)


def all_keys(cls: type) -> list[str]:
    """Every dotted key of a config dataclass, nested ones included."""
    keys = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        t = hints[f.name]
        if dataclasses.is_dataclass(t):
            keys += [f"{f.name}.{k}" for k in all_keys(t)]
        else:
            keys.append(f.name)
    return keys


def _unknown(key: str, cls: type, where: str) -> GritError:
    close = difflib.get_close_matches(key, all_keys(cls), n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else f"; valid keys: {', '.join(all_keys(cls))}"
    return GritError(f"unknown config key '{key}' in {where}{hint}")


def _coerce(value: Any, t: Any, key: str, where: str) -> Any:
    origin = typing.get_origin(t)
    args = typing.get_args(t)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, key, where)
            except GritError as e:
                errors.append(e)
        raise errors[0] if errors else GritError(f"config key '{key}' in {where} cannot be {value!r}")
    if origin is typing.Literal:
        if value not in args:
            raise GritError(
                f"config key '{key}' in {where} must be one of {', '.join(map(repr, args))}, not {value!r}"
            )
        return value
    if origin in (tuple, list):
        if isinstance(value, str):
            value = [v.strip() for v in value.split(",") if v.strip()]
        if not isinstance(value, list | tuple):
            raise GritError(f"config key '{key}' in {where} must be a list, not {value!r}")
        inner = args[0] if args else Any
        items = [_coerce(v, inner, key, where) for v in value]
        return tuple(items) if origin is tuple else items
    if t is Any:
        return value
    if t is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
        raise GritError(f"config key '{key}' in {where} must be true or false, not {value!r}")
    if t is int:
        if isinstance(value, bool):
            raise GritError(f"config key '{key}' in {where} must be an integer, not {value!r}")
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise GritError(f"config key '{key}' in {where} must be an integer, not {value!r}") from None
        if not math.isfinite(f) or f != int(f):
            raise GritError(f"config key '{key}' in {where} must be an integer, not {value!r}")
        return int(f)
    if t is float:
        if isinstance(value, bool):
            raise GritError(f"config key '{key}' in {where} must be a number, not {value!r}")
        try:
            f = float(value)
        except (TypeError, ValueError):
            raise GritError(f"config key '{key}' in {where} must be a number, not {value!r}") from None
        if not math.isfinite(f):
            raise GritError(f"config key '{key}' in {where} must be a finite number, not {value!r}")
        return f
    if t is str:
        return str(value)
    if t is Path:
        return Path(value)
    return value


# Numeric config values are >= 0 unless their field says otherwise: most are counts, lengths,
# durations, scales or coefficients, where a negative value (or NaN, rejected by _coerce) is a typo.
def signed(default: Any) -> Any:
    """A numeric field that may be negative (an angle, an offset)."""
    return dataclasses.field(default=default, metadata={"min": None})


def positive(default: Any) -> Any:
    """A numeric field that must be > 0 (a period, a resolution, a learning rate, a count of one or more)."""
    return dataclasses.field(default=default, metadata={"min": 0, "open": True})


def at_least(default: Any, lo: float) -> Any:
    """A numeric field that must be >= lo."""
    return dataclasses.field(default=default, metadata={"min": lo})


def _check_range(value: Any, f: dataclasses.Field, key: str, where: str) -> None:
    lo, open_ = f.metadata.get("min", 0), f.metadata.get("open", False)
    items = value if isinstance(value, tuple | list) else (value,)
    for x in items:
        if lo is None or isinstance(x, bool) or not isinstance(x, int | float):
            continue
        if x < lo or (open_ and x == lo):
            bound = f"greater than {lo}" if open_ else (f"at least {lo}" if lo else "zero or more")
            what = key if key.startswith("--") else f"config key '{key}' in {where}"
            raise GritError(f"{what} must be {bound}, not {value!r}")


def check_options(opts: Any, flags: Mapping[str, str] | None = None) -> None:
    """Check a command's options dataclass against its fields' ranges; errors name the flag (--num-envs,
    or `flags[field]` where the flag is not the field's name)."""
    for f in dataclasses.fields(opts):
        v = getattr(opts, f.name)
        if v is not None and not dataclasses.is_dataclass(v):
            flag = (flags or {}).get(f.name, "--" + f.name.replace("_", "-"))
            _check_range(v, f, flag, "the options")


def _apply(cfg: T, data: Mapping[str, Any], where: str, prefix: str = "", root: type | None = None) -> T:
    root = root or type(cfg)
    hints = typing.get_type_hints(type(cfg))
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    names = set(fields)
    changes = {}
    for k, v in data.items():
        full = f"{prefix}{k}"
        if k not in names:
            raise _unknown(full, root, where)
        t = hints[k]
        if dataclasses.is_dataclass(t):
            if not isinstance(v, Mapping):
                raise GritError(f"config key '{full}' in {where} is a section; set its keys, e.g. '{full}.…'")
            changes[k] = _apply(getattr(cfg, k), v, where, f"{full}.", root)
        else:
            changes[k] = _coerce(v, t, full, where)
            _check_range(changes[k], fields[k], full, where)
    return dataclasses.replace(cfg, **changes)


def build(cls: type[T], data: Mapping[str, Any], where: str) -> T:
    """A config of `cls` from plain data (a stored config's to_dict() form): the defaults, with the keys of
    `data` checked and set as a TOML file's are; `where` names the data's source in errors."""
    return _apply(cls(), data, where)


def _parse_scalar(text: str) -> Any:
    """Parse an override value as TOML (numbers, booleans, arrays, quoted strings), else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(overrides: Iterable[str]) -> dict[str, Any]:
    """['a.b=1', 'c=x'] -> {'a': {'b': 1}, 'c': 'x'}."""
    out: dict[str, Any] = {}
    for o in overrides:
        if "=" not in o:
            raise GritError(
                f"override '{o}' is not of the form key=value (e.g. --set ppo.learning_rate=3e-4)"
            )
        key, text = o.split("=", 1)
        key = key.strip()
        if not key:
            raise GritError(f"override '{o}' has an empty key")
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise GritError(f"override '{o}' sets a key inside '{p}', which is a value")
        node[parts[-1]] = _parse_scalar(text.strip())
    return out


def load_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.exists():
        raise GritError(f"config file {path} does not exist")
    if not path.is_file():
        raise GritError(f"config file {path} is a folder: give a TOML file")
    try:
        return tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise GritError(f"config file {path} is not valid TOML ({e})") from e


def resolve(
    cls: type[T],
    config_file: str | Path | None = None,
    overrides: Iterable[str] = (),
    base: T | None = None,
) -> T:
    """Defaults of `cls` (or `base`), then the TOML file, then the dotted overrides."""
    cfg = base if base is not None else cls()
    if config_file:
        cfg = _apply(cfg, load_toml(config_file), str(config_file))
    if overrides:
        cfg = _apply(cfg, parse_overrides(overrides), "--set")
    return cfg


def field_help(cls: type) -> dict[str, str]:
    """Field docstrings of a dataclass (the string literal after each field), for --help."""
    import ast
    import inspect

    try:
        tree = ast.parse(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    out = {}
    for a, b in zip(body, body[1:], strict=False):
        if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name):
            if (
                isinstance(b, ast.Expr)
                and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)
            ):
                out[a.target.id] = b.value.value.strip()
    return out
