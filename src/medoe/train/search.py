"""Sweep dimensions: grids, sampled ranges and ties, and the points of a sweep.

A config's ``sweep:`` maps ``algo.<field>`` to one of

* a list: a grid dimension (every value, crossed with the other grid dimensions);
* ``loguniform(lo, hi)``: sampled log-uniformly in [lo, hi] (0 < lo < hi);
* ``uniform(lo, hi)``: sampled uniformly in [lo, hi];
* ``choice([v1, v2, ...])``: one of the values, uniformly;
* an expression of other fields, a **tie**: ``2 * algo.lr_actor`` (numbers, ``algo.<field>``, + - * / **),
  computed per point from the point's values (or the config's value of a field the sweep does not set).

A sweep with any sampled dimension draws ``samples`` points with ``numpy.random.default_rng(sample_seed)``,
the dimensions in sorted key order, so the points depend on the sweep and the seed only; grid lists and sampled
dimensions do not mix (write the list as ``choice([...])``). Each point is crossed with the seeds.

Per-run hyperparameters (``algo.HYPER_PATHS``: learning rates, entropy, gamma, ...) vary inside one compiled
population. Other fields (PPO epochs, network sizes, QMIX's target-update kind) change the compiled program:
``static_keys`` names them, ``medoe tune`` runs one population per distinct combination of their values, and
``medoe train`` refuses them.
"""

from __future__ import annotations

import ast
import dataclasses
import itertools
import math
import re
from typing import Any

import numpy as np
import yaml

from ..core.config import ConfigError, yaml_load

FORMS = "a list (grid), 'loguniform(lo, hi)', 'uniform(lo, hi)', 'choice([v1, v2, ...])' or a tie such as " \
        "'2 * algo.lr_actor'"
_RANGE = re.compile(r"^\s*(loguniform|uniform)\s*\(\s*([^,]+?)\s*,\s*([^,]+?)\s*\)\s*$")
_CHOICE = re.compile(r"^\s*choice\s*\((.*)\)\s*$", re.S)


@dataclasses.dataclass(frozen=True)
class Grid:
    values: tuple


@dataclasses.dataclass(frozen=True)
class Range:
    kind: str          # "loguniform" or "uniform"
    lo: float
    hi: float

    def draw(self, rng: np.random.Generator) -> float:
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.lo), math.log(self.hi))))
        return float(rng.uniform(self.lo, self.hi))


@dataclasses.dataclass(frozen=True)
class Choice:
    values: tuple

    def draw(self, rng: np.random.Generator):
        return self.values[int(rng.integers(len(self.values)))]


@dataclasses.dataclass(frozen=True)
class Tie:
    expr: str
    refs: tuple        # the algo.<field> keys it reads

    def value(self, point: dict, default) -> float:
        env = {k: point[k] if k in point else default(k) for k in self.refs}
        return float(_evaluate(ast.parse(self.expr, mode="eval").body, env))


Dimension = Grid | Range | Choice | Tie


def _evaluate(node, env):
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _evaluate(node.operand, env)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)):
        a, b = _evaluate(node.left, env), _evaluate(node.right, env)
        if isinstance(node.op, ast.Add):
            return a + b
        if isinstance(node.op, ast.Sub):
            return a - b
        if isinstance(node.op, ast.Mult):
            return a * b
        if isinstance(node.op, ast.Div):
            return a / b if b else math.nan
        return a ** b
    key = _dotted(node)
    if key is not None and key in env:
        return env[key]
    raise ValueError(ast.unparse(node))


def _dotted(node) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        return ".".join([node.id, *reversed(parts)])
    return None


def _refs(node) -> list[str]:
    if isinstance(node, ast.Attribute):
        key = _dotted(node)
        return [key] if key else []
    return [k for child in ast.iter_child_nodes(node) for k in _refs(child)]


def parse_dimension(key: str, spec: Any, convert_value) -> Dimension:
    """The dimension ``sweep.<key>`` describes; ``convert_value(value, path)`` checks one value against the
    field's type and range (raising ConfigError naming ``path``)."""
    where = f"sweep.{key}"
    if isinstance(spec, (list, tuple)):
        if not spec:
            raise ConfigError(f"{where}: got an empty list; expected at least one value")
        return Grid(tuple(convert_value(v, f"{where}[{i}]") for i, v in enumerate(spec)))
    if not isinstance(spec, str):
        raise ConfigError(f"{where}: got {spec!r}; expected {FORMS}")
    m = _RANGE.match(spec)
    if m:
        kind = m.group(1)
        try:
            lo, hi = float(m.group(2)), float(m.group(3))
        except ValueError:
            raise ConfigError(f"{where}: got {spec!r}; the bounds of {kind}(lo, hi) must be numbers") from None
        if not lo < hi:
            raise ConfigError(f"{where}: got {spec!r}; expected lo < hi")
        if kind == "loguniform" and lo <= 0:
            raise ConfigError(f"{where}: got {spec!r}; loguniform needs 0 < lo < hi")
        convert_value(lo, f"{where} (lower bound)")
        convert_value(hi, f"{where} (upper bound)")
        return Range(kind, lo, hi)
    m = _CHOICE.match(spec)
    if m:
        try:
            values = yaml_load(m.group(1))
        except yaml.YAMLError:
            values = None
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: got {spec!r}; expected choice([v1, v2, ...]) with at least one value")
        return Choice(tuple(convert_value(v, f"{where} choice {i}") for i, v in enumerate(values)))
    if "algo." in spec:
        try:
            tree = ast.parse(spec, mode="eval").body
        except SyntaxError:
            raise ConfigError(f"{where}: got {spec!r}; a tie is an arithmetic expression such as "
                              f"'2 * algo.lr_actor'") from None
        refs = tuple(dict.fromkeys(_refs(tree)))
        try:
            _evaluate(tree, {k: 1.0 for k in refs})
        except ValueError as err:
            raise ConfigError(f"{where}: got {spec!r}; a tie may use numbers, algo.<field> and + - * / ** "
                              f"only (not {err})") from None
        if key in refs:
            raise ConfigError(f"{where}: got {spec!r}; a tie cannot refer to itself")
        return Tie(spec, refs)
    raise ConfigError(f"{where}: got {spec!r}; expected {FORMS}")


def is_sampled(dims: dict[str, Dimension]) -> bool:
    return any(isinstance(d, (Range, Choice)) for d in dims.values())


def points(dims: dict[str, Dimension], samples: int | None, seed: int, default, convert=None) -> list[dict]:
    """The sweep's points (dicts ``algo.<field> -> value``), ties filled in; ``default(key)`` gives a field's
    config value where a tie reads a field the sweep does not set; ``convert(key, value)`` checks a drawn or
    tied value against its field (type and range; integer fields get the nearest integer)."""
    convert = convert or (lambda k, v: v)
    ties = {k: d for k, d in dims.items() if isinstance(d, Tie)}
    for k, t in ties.items():
        chained = [r for r in t.refs if r in ties]
        if chained:
            raise ConfigError(f"sweep.{k}: ties {chained[0]}, itself a tie; tie to a sampled, grid or fixed field")
    free = {k: d for k, d in dims.items() if not isinstance(d, Tie)}
    if is_sampled(dims):
        grids = [k for k, d in free.items() if isinstance(d, Grid)]
        if grids:
            raise ConfigError(f"sweep.{grids[0]}: a grid list in a sampled sweep; write it as choice([...]) "
                              f"(or make every dimension a list for a grid)")
        if not samples:
            raise ConfigError("samples: the sweep has sampled dimensions; set samples: N (the number of points)")
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(samples):
            drawn = {k: free[k].draw(rng) for k in sorted(free)}
            out.append({k: convert(k, v) if isinstance(free[k], Range) else v for k, v in drawn.items()})
    else:
        if samples:
            raise ConfigError(f"samples: got {samples}, but the sweep has no sampled dimension; expected "
                              f"loguniform/uniform/choice dimensions, or no samples")
        keys = list(free)
        out = [dict(zip(keys, combo)) for combo in itertools.product(*(free[k].values for k in keys))] or [{}]
    for p in out:
        for k, t in ties.items():
            value = t.value(p, default)
            if not math.isfinite(value):
                raise ConfigError(f"sweep.{k}: the tie {t.expr!r} gives {value} at {p}; expected a finite number")
            p[k] = convert(k, value)
    return [{k: p[k] for k in dims if k in p} for p in out]
