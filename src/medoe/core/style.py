"""How every figure and table of the project names, orders and colours the arms, and draws its bands.

* **Names**: the paper's for the main arms (Naive STC, STC + BP, MEDoE, IPPO, MAPPO, QMIX); an ablation cell
  keeps its config name ``medoe-XYZ`` everywhere (``ABLATION_LEGEND`` says what the letters mean).
* **Order and colour**: one fixed order and one colour per arm across every figure (``curves.png`` of a
  curriculum, the report's figures); a user's arm gets a colour from its name, the same in every figure.
* **Bands**: one rule project-wide (``band``): with 5 or more runs the Student-t 95% CI of the mean; with 2 to
  4 runs the range of the runs (min–max), labelled as such, because a t band at n = 2 is ±12.7 standard
  errors; no band for one run. Bands are clipped to the metric's bounds where it has them ([0, 1] for the
  normalised return).
"""

from __future__ import annotations

import zlib

import numpy as np

from .stats import mean_ci95

ARM_NAMES = {"naive": "Naive STC", "bp": "STC + BP", "medoe": "MEDoE", "ippo": "IPPO", "mappo": "MAPPO",
             "qmix": "QMIX"}
ABLATION_CELLS = [f"medoe-{t}{a}{k}" for t in "T-" for a in "a-" for k in "k-"]
ARM_ORDER = [*ARM_NAMES, *ABLATION_CELLS]
ABLATION_LEGEND = ("Ablation cells are named medoe-XYZ: X = T where the temperature is modulated, Y = a where "
                   "the entropy coefficient α is, Z = k where the KL coefficient κ is, and - where that "
                   "coefficient is not modulated. By construction medoe-Tak is MEDoE, and medoe---- (nothing "
                   "modulated, behaviour prior kept) is STC + BP.")

_COLOURS = {"naive": "#1f77b4", "bp": "#ff7f0e", "medoe": "#2ca02c", "ippo": "#d62728", "mappo": "#9467bd",
            "qmix": "#8c564b", "medoe-Tak": "#2ca02c", "medoe-Ta-": "#e377c2", "medoe-T-k": "#7f7f7f",
            "medoe-T--": "#bcbd22", "medoe--ak": "#17becf", "medoe--a-": "#000000", "medoe---k": "#aec7e8",
            "medoe----": "#ff7f0e"}
_SPARE = ["#98df8a", "#ff9896", "#c5b0d5", "#c49c94", "#f7b6d2", "#dbdb8d", "#9edae5", "#ffbb78", "#393b79",
          "#637939", "#8c6d31", "#843c39"]

#: runs below which a band is the runs' range rather than the t interval
MIN_RUNS_FOR_CI = 5


def arm_label(arm: str) -> str:
    """The arm's name in every figure and table: the paper's for the main arms, the config name otherwise."""
    return ARM_NAMES.get(arm, arm)


def arm_colour(arm: str) -> str:
    """The arm's colour, the same in every figure."""
    return _COLOURS.get(arm) or _SPARE[zlib.crc32(arm.encode()) % len(_SPARE)]


def arm_sort_key(arm: str) -> tuple:
    """Arms in the fixed order (main arms, then the ablation cells), others after them by name."""
    return (ARM_ORDER.index(arm), "") if arm in ARM_ORDER else (len(ARM_ORDER), arm)


def band(values, bounds: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(mean, lower, upper, what the band is) over runs at each evaluation of ``values`` ``[runs, evals]``."""
    values = np.asarray(values, float)
    n = values.shape[0] if values.ndim == 2 else 0
    if n == 0:
        empty = np.asarray([])
        return empty, empty, empty, "no runs"
    stats = [mean_ci95(values[:, j]) for j in range(values.shape[1])]
    mean = np.array([m for m, _ in stats])
    if n >= MIN_RUNS_FOR_CI:
        ci = np.array([c for _, c in stats])
        lo, hi, what = mean - ci, mean + ci, "95% CI of the mean (Student t)"
    elif n >= 2:
        lo, hi, what = values.min(axis=0), values.max(axis=0), f"range of the runs (min–max, n < {MIN_RUNS_FOR_CI})"
    else:
        lo, hi, what = mean, mean, "one run: no band"
    if bounds is not None:
        lo, hi = np.clip(lo, *bounds), np.clip(hi, *bounds)
    return mean, lo, hi, what


__all__ = ["ARM_NAMES", "ARM_ORDER", "ABLATION_CELLS", "ABLATION_LEGEND", "MIN_RUNS_FOR_CI", "arm_label",
           "arm_colour", "arm_sort_key", "band"]
