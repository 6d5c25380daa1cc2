"""Typed configuration: dataclasses loaded from YAML, dotted overrides, validation.

Every config is a tree of dataclasses. ``from_dict`` converts a plain dict (from YAML) into that tree and
checks every value against its field's type and range before any work starts; ``to_dict`` turns it back
into plain data, which is what we save beside every result. A bad value raises ``ConfigError`` with the
dotted key, the value given and what is allowed.

Field constraints are declared with ``param(default, ge=..., gt=..., le=..., lt=..., doc=...)``; choices
are ``typing.Literal`` types. A dataclass may define ``validate(self, path)`` for cross-field checks, and
a classmethod ``_config_from_dict(data, path)`` to take over its own conversion (used for the
environment section, whose dataclass depends on the environment's id).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import json
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence, Union, get_args, get_origin

import yaml


class _Loader(yaml.SafeLoader):
    """YAML with the 1.2 core schema's booleans: only true/false, so ``off``, ``no``, ``on`` stay strings."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag not in ("tag:yaml.org,2002:bool",
                                                                      "tag:yaml.org,2002:float")]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                              list("tTfF"))
# Floats as in YAML 1.2 (so 1e-3 is a number, not a string), with PyYAML's underscores, inf and nan.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?(?:[0-9][0-9_]*)?\.[0-9_]*(?:[eE][-+]?[0-9]+)?|[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+"
               r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
    list("-+0123456789."))


def yaml_load(text: str):
    return yaml.load(text, Loader=_Loader)


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


def param(default: Any = dataclasses.MISSING, *, ge=None, gt=None, le=None, lt=None, doc: str = "",
          default_factory: Any = dataclasses.MISSING, added: str | None = None, identity: bool = True):
    """A dataclass field with an optional numeric range and a one-line description.

    ``added`` (the medoe version that added the field): at its default the field is left out of the config's
    hash form (``hash_form``, ``config_hash``), so run folders, zoo teams and curriculum stages written before
    the field existed keep their hashes, resume and are reused; set to anything else it counts.
    ``identity=False``: the field never counts (where results are *sent*, e.g. ``log.trackers``: a run resumed
    with another tracker is the same run)."""
    meta = {"ge": ge, "gt": gt, "le": le, "lt": lt, "doc": doc, "added": added, "identity": identity}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    if isinstance(default, (list, dict, set)):
        value = default
        return dataclasses.field(default_factory=lambda: copy.deepcopy(value), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _describe(tp: Any) -> str:
    origin = get_origin(tp)
    if tp is type(None):
        return "null"
    if origin is Literal:
        return "one of " + ", ".join(str(a).lower() if isinstance(a, bool) else repr(a) for a in get_args(tp))
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in get_args(tp))
    if origin in (list, tuple, Sequence):
        args = [a for a in get_args(tp) if a is not Ellipsis]
        return f"a list of {_describe(args[0])}" if args else "a list"
    if origin in (dict, Mapping):
        k, v = get_args(tp)
        return f"a mapping from {_describe(k)} to {_describe(v)}"
    if dataclasses.is_dataclass(tp):
        return f"a mapping (section {tp.__name__})"
    return {int: "an integer", float: "a number", bool: "true or false", str: "a string"}.get(tp, str(tp))


def _range_text(meta: Mapping) -> str:
    parts = []
    for key, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        if meta.get(key) is not None:
            parts.append(f"{sym} {meta[key]}")
    return " and ".join(parts)


def _fail(path: str, value: Any, allowed: str) -> typing.NoReturn:
    raise ConfigError(f"{path or '<root>'}: got {value!r}; expected {allowed}")


def _check_range(path: str, value: Any, meta: Mapping, tp: Any, given: Any) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return
    ok = True
    if meta.get("gt") is not None and not value > meta["gt"]:
        ok = False
    if meta.get("ge") is not None and not value >= meta["ge"]:
        ok = False
    if meta.get("lt") is not None and not value < meta["lt"]:
        ok = False
    if meta.get("le") is not None and not value <= meta["le"]:
        ok = False
    if isinstance(value, float) and not math.isfinite(value):
        rng = _range_text(meta)
        _fail(path, given, f"a finite number{' ' + rng if rng else ''}")
    if not ok:
        _fail(path, given, f"{_describe(tp)} {_range_text(meta)}")


def convert(tp: Any, value: Any, path: str, meta: Mapping | None = None) -> Any:
    """Convert ``value`` to type ``tp`` or raise ConfigError naming ``path``."""
    meta = meta or {}
    origin = get_origin(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None:
            if type(None) in args:
                return None
            _fail(path, value, _describe(tp))
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return convert(arg, value, path, meta)
            except ConfigError as err:
                errors.append(err)
        if len(errors) == 1:
            raise errors[0]
        _fail(path, value, _describe(tp) + (f" ({_range_text(meta)})" if _range_text(meta) else ""))
    if origin is Literal:
        choices = get_args(tp)
        if value in choices and type(value) in {type(c) for c in choices}:
            return value
        _fail(path, value, _describe(tp))
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, path)
    if tp is bool:
        if isinstance(value, bool):
            return value
        _fail(path, value, "true or false")
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
                value = int(value)
            else:
                _fail(path, value, _describe(tp) + (f" {_range_text(meta)}" if _range_text(meta) else ""))
        _check_range(path, value, meta, tp, value)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(path, value, _describe(tp) + (f" {_range_text(meta)}" if _range_text(meta) else ""))
        given, value = value, float(value)
        _check_range(path, value, meta, tp, given)
        return value
    if tp is str:
        if isinstance(value, str):
            return value
        _fail(path, value, "a string")
    if origin in (list, tuple, Sequence):
        if not isinstance(value, (list, tuple)):
            _fail(path, value, _describe(tp))
        args = [a for a in get_args(tp) if a is not Ellipsis]
        item_tp = args[0] if args else Any
        items = [convert(item_tp, v, f"{path}[{i}]", meta) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            _fail(path, value, _describe(tp))
        k_tp, v_tp = get_args(tp)
        out = {}
        for k, v in value.items():
            if k_tp is int and isinstance(k, str) and k.lstrip("-").isdigit():
                k = int(k)
            key = convert(k_tp, k, f"{path}.{k}", {})
            out[key] = convert(v_tp, v, f"{path}.{k}", meta)
        return out
    raise TypeError(f"unsupported config type {tp!r} at {path}")


@functools.lru_cache(maxsize=None)
def _type_hints(cls) -> dict[str, Any]:
    """``cls``'s resolved field types, once per class (``typing.get_type_hints`` evaluates every annotation
    string each call: a millisecond a class, which a sampled sweep paid per drawn value; read-only)."""
    return typing.get_type_hints(cls)


def from_dict(cls, data: Any, path: str = ""):
    """Build dataclass ``cls`` from a mapping, validating every field; unknown keys are errors."""
    hook = getattr(cls, "_config_from_dict", None)
    if hook is not None:
        return hook(data, path)
    return build_dataclass(cls, data, path)


def build_dataclass(cls, data: Any, path: str = ""):
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        _fail(path, data, f"a mapping (section {cls.__name__})")
    hints = _type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in data if k not in fields]
    if unknown:
        key = unknown[0]
        where = f"{path}.{key}" if path else str(key)
        raise ConfigError(f"{where}: unknown key; allowed keys{' in ' + path if path else ''}: "
                          + ", ".join(sorted(fields)))
    kwargs = {}
    for name, f in fields.items():
        sub = f"{path}.{name}" if path else name
        if name in data:
            kwargs[name] = convert(hints[name], data[name], sub, f.metadata)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{sub}: missing; expected {_describe(hints[name])}")
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate(path)
    return obj


def to_dict(obj: Any) -> Any:
    """Plain-data form of a config tree (what YAML and JSON can hold)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        hook = getattr(obj, "_config_to_dict", None)          # a section written in its own form
        if hook is not None:
            return to_dict(hook())
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, Mapping):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def hash_form(obj: Any) -> Any:
    """``to_dict`` less every field marked ``added`` (``param``) that is at its default, and every field marked
    ``identity=False``: what identifies a config, the same before and after a field is added."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if getattr(obj, "_config_to_dict", None) is not None:
            return to_dict(obj)
        return {f.name: hash_form(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if f.metadata.get("identity", True)
                and not (f.metadata.get("added") and getattr(obj, f.name) == _field_default(f))}
    if isinstance(obj, (list, tuple)):
        return [hash_form(v) for v in obj]
    if isinstance(obj, Mapping):
        return {k: hash_form(v) for k, v in obj.items()}
    return obj


def config_hash(obj: Any) -> str:
    """A short, stable hash of a config's plain-data form (``hash_form``: fields added later count only when
    they are set away from their default)."""
    blob = json.dumps(hash_form(obj), sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def parse_override(text: str) -> tuple[list[str], Any]:
    """``a.b.c=value`` -> (["a", "b", "c"], parsed value). Values are parsed as YAML scalars/lists."""
    if "=" not in text:
        raise ConfigError(f"override {text!r}: expected KEY=VALUE, e.g. algo.lr_actor=0.01")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"override {text!r}: the key must be dotted names, e.g. algo.lr_actor")
    try:
        value = yaml_load(raw) if raw.strip() else ""
    except yaml.YAMLError as err:
        raise ConfigError(f"override {key}: cannot parse {raw!r}: {err}") from None
    return key.split("."), value


def apply_overrides(data: dict, overrides: Sequence[str]) -> dict:
    """Return a copy of ``data`` with each ``a.b=value`` override set (sections are created as needed)."""
    data = copy.deepcopy(data)
    for text in overrides:
        keys, value = parse_override(text)
        node = data
        for i, k in enumerate(keys):
            last = i == len(keys) - 1
            if isinstance(node, list):      # an index into a list, e.g. sources.0.seeds
                if not k.isdigit() or int(k) >= len(node):
                    raise ConfigError(f"override {text!r}: {'.'.join(keys[:i])} is a list of {len(node)}; "
                                      f"expected an index 0..{len(node) - 1}, got {k!r}")
                k = int(k)
                if last:
                    node[k] = value
                    break
                node = node[k]
                continue
            if not isinstance(node, dict):
                raise ConfigError(f"override {text!r}: {'.'.join(keys[:i])} is a value, not a section")
            if last:
                node[k] = value
                break
            nxt = node.get(k)
            if nxt is None:
                nxt = node[k] = {}
            if not isinstance(nxt, (dict, list)):
                raise ConfigError(f"override {text!r}: {'.'.join(keys[:i + 1])} is a value, not a section")
            node = nxt
    return data


def load_yaml(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = yaml_load(path.read_text()) or {}
    except yaml.YAMLError as err:
        raise ConfigError(f"config file {str(path)!r} is not valid YAML: {err}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r}: expected a mapping at the top level")
    return data


def dump_yaml(obj: Any) -> str:
    return yaml.safe_dump(to_dict(obj), sort_keys=False, default_flow_style=None, width=100)


def field_info(cls, dotted: str) -> tuple[Any, Mapping]:
    """(type, metadata) of the field at ``dotted`` inside dataclass ``cls``."""
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if part not in fields:
            raise KeyError(dotted)
        tp = _type_hints(cls)[part]
        if i == len(parts) - 1:
            return tp, fields[part].metadata
        cls = tp
    raise KeyError(dotted)
