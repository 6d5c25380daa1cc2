"""``medoe tune CONFIG``: random search over one population, the paper's tuning protocol (appendix, "Tuning
information for source tasks" / "for MAPPO and QMIX baselines").

1. **Search.** The config's sweep (``medoe.train.search``: sampled ranges, choices, ties, grids) gives the points;
   each point is one run (seed ``cfg.seed``: every point sees the same seed, so their differences are not
   seed luck of one against another). Points that differ in a field that changes the compiled program (PPO
   epochs, network sizes: ``train.config.static_keys``) are grouped, one population per distinct combination of
   those values, run one after another in ``OUT/search/<group>``.
2. **Metric** per run from its evaluations (``metrics.jsonl``): ``final`` the last evaluation, ``auc`` the
   mean over all evaluations (the area under the learning curve over the budget, evaluations being evenly
   spaced), ``last-k`` the mean of the last ``k`` (default; less noisy than one evaluation).
3. **Re-evaluation.** The ``top`` best points run again on ``seeds`` fresh seeds (``cfg.seed + 1`` ...), in
   ``OUT/reeval/<group>``; the winner is the best mean over those seeds, not the luckiest single run.
4. **Outputs** in OUT: ``tune.json`` (every point, its values and metric; the re-evaluation), ``tune.md`` (the
   ranked table), ``best.yaml`` (the winner's values as a config fragment: ``medoe train CONFIG`` with it
   merged trains the winner), and ``tune-<field>.png``: the metric against each sampled dimension.

Every population is a normal run directory; a rerun skips those with a ``summary.json`` and resumes the rest
from their checkpoints, so a killed search picks up where it stopped.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

from ..core.config import ConfigError, convert, field_info
from ..core.curves import eval_curve, last_k_mean
from ..core.io import folder_lock, write_json, write_text
from ..core.records import SummaryRecord, read_summary
from ..train.config import TrainConfig, load_config, static_keys, sweep_dimensions, sweep_points
from ..train.search import Range, Tie
from ..core.stats import mean_ci95

METRICS = ("final", "auc", "last-k")


def run_metric(run_dir: Path, metric: str, k: int = 5) -> float:
    """A run's score from its evaluation records (normalised return where the env defines it, else team
    return)."""
    _, values = eval_curve(run_dir)
    if not values:
        raise ConfigError(f"{run_dir}: no evaluations in metrics.jsonl; tune needs eval.period > 0")
    if metric == "final":
        return float(values[-1])
    return last_k_mean(values, None if metric == "auc" else k)


def _group_label(static: dict) -> str:
    if not static:
        return "all"
    parts = []
    for k, v in static.items():
        text = str(v).replace(" ", "").replace("[", "").replace("]", "").replace(",", "x")
        parts.append(f"{k.rsplit('.', 1)[1]}-{text}")
    return "_".join(parts)


def _with_static(cfg: TrainConfig, static: dict) -> TrainConfig:
    algo = cfg.algo
    for key, value in static.items():
        path = key.split(".")[1:]
        tp, meta = field_info(type(cfg.algo), ".".join(path))
        value = convert(tp, value, f"sweep.{key}", meta)
        algo = _replace_path(algo, path, value)
    return dataclasses.replace(cfg, algo=algo)


def _replace_path(obj, path, value):
    if len(path) == 1:
        return dataclasses.replace(obj, **{path[0]: value})
    return dataclasses.replace(obj, **{path[0]: _replace_path(getattr(obj, path[0]), path[1:], value)})


def _groups(cfg: TrainConfig, points: list[dict]) -> list[tuple[dict, list[int]]]:
    """(static values, indices of the points that have them), in order of first appearance."""
    static = static_keys(cfg)
    groups: dict[str, tuple[dict, list[int]]] = {}
    for i, p in enumerate(points):
        values = {k: p[k] for k in static}
        groups.setdefault(json.dumps(values, sort_keys=True, default=str), (values, []))[1].append(i)
    return list(groups.values())


def _train(cfg: TrainConfig, out: Path, progress: str | None) -> SummaryRecord:
    from ..core.config import dump_yaml
    from ..train.trainers import make_trainer
    saved = out / "config.yaml"
    from ..train.config import load_config, run_identity
    if saved.exists() and saved.read_text() != dump_yaml(cfg) and (
            run_identity(load_config(saved)) != run_identity(cfg)):
        raise ConfigError(f"--out: {out} holds a population of another search (its config.yaml differs: other "
                          f"points, budget or settings); use another --out, or remove it")
    if (out / "summary.json").exists():
        return read_summary(out / "summary.json")
    return read_summary(make_trainer(cfg, out, resume=True, progress=progress).run())


def _populations(cfg: TrainConfig, points: list[dict], seeds: int, seed: int, root: Path, progress,
                 label: str) -> list[list[Path]]:
    """Train every point on ``seeds`` seeds from ``seed``: per point, its run directories."""
    from ..core.config import from_dict, to_dict
    dirs: list[list[Path]] = [[] for _ in points]
    per_run = [k for k in sweep_dimensions(cfg) if k not in static_keys(cfg)]
    groups = _groups(cfg, points)
    configs = []
    for static, idx in groups:          # every group's config built and validated before any trains
        if not per_run and len(idx) > 1:
            raise ConfigError(f"samples: {len(idx)} points share every value ({static}); a sweep of fields that "
                              f"change the compiled program has few distinct points: lower samples or write a grid")
        gcfg = dataclasses.replace(_with_static(cfg, static), sweep={}, samples=None, seeds=seeds, seed=seed,
                                   sweep_points=[{k: points[i][k] for k in per_run} for i in idx] if per_run else [],
                                   name=f"{cfg.name}-{label}-{_group_label(static)}")
        configs.append(from_dict(TrainConfig, to_dict(gcfg)))
    for g, ((static, idx), gcfg) in enumerate(zip(groups, configs), 1):
        name = _group_label(static)
        print(f"[{label} {g}/{len(groups)}] {name}: {len(idx)} point(s) x {seeds} seed(s)", flush=True)
        summary = _train(gcfg, root / label / name, progress)
        names = [r.name for r in summary.per_run]
        for j, i in enumerate(idx):
            dirs[i] = [root / label / name / names[j * seeds + s] for s in range(seeds)]
    return dirs


@dataclasses.dataclass
class SearchPoint:
    """One sampled point (dimension -> value) and its search run's metric."""
    values: dict
    score: float


@dataclasses.dataclass
class Reevaluated:
    """One of the best points (``point``: its index in the search) trained again on fresh seeds."""
    point: int
    values: dict
    search: float                  # its search run's metric
    mean: float
    ci95: float
    per_seed: list[float]


@dataclasses.dataclass
class TuneResult:
    """What ``tune`` found, as ``tune.json`` holds it; ``winner``: the best re-evaluated point's values."""
    config: str
    overrides: list[str]
    metric: str
    k: int
    samples: int
    sample_seed: int
    seed: int
    reeval_seeds: int
    top: int
    total_steps: int
    search_s: float
    reeval_s: float
    points: list[SearchPoint]
    reeval: list[Reevaluated]
    winner: dict


def tune(config: str | Path, overrides=(), out: str | Path | None = None, samples: int | None = None,
         metric: str = "last-k", k: int = 5, seeds: int = 3, top: int = 5, progress: str | None = None) -> TuneResult:
    if metric not in METRICS:
        raise ConfigError(f"--metric: got {metric!r}; allowed: {', '.join(METRICS)}")
    for flag, value in (("--seeds", seeds), ("--top", top), ("--last-k", k)):
        if value < 1:
            raise ConfigError(f"{flag}: got {value}; expected an integer >= 1")
    if samples is not None and samples < 1:
        raise ConfigError(f"tune --samples: got {samples}; expected a whole number >= 1 (leave it out for the "
                          f"config's samples)")
    extra = [*overrides, *([f"samples={samples}"] if samples is not None else [])]
    cfg = load_config(config, extra)
    if not cfg.sweep:
        raise ConfigError(f"{config}: sweep: empty; tune needs dimensions to search (e.g. algo.ent_coef: "
                          f"loguniform(1e-5, 1e-2))")
    if cfg.eval.period in (0, None):
        raise ConfigError("eval.period: tune scores runs by their evaluations; expected a period > 0")
    root = Path(out) if out else Path(cfg.out_dir) / f"tune-{cfg.name}"
    root.mkdir(parents=True, exist_ok=True)
    with folder_lock(root, "tune folder"):          # one search writes a folder at a time
        dims = sweep_dimensions(cfg)
        points = sweep_points(cfg)
        t0 = time.perf_counter()
        print(f"tune {cfg.name}: {len(points)} points, {len(_groups(cfg, points))} population(s) "
              f"({', '.join(static_keys(cfg)) or 'no field changes the compiled program'}), {cfg.total_steps:,} "
              f"steps each; then the best {top} on {seeds} fresh seeds; metric {metric}"
              f"{f' (k = {k})' if metric == 'last-k' else ''}; results in {root}/", flush=True)
        search_dirs = _populations(cfg, points, 1, cfg.seed, root, progress, "search")
        scores = [run_metric(d[0], metric, k) for d in search_dirs]
        search_s = time.perf_counter() - t0
        order = sorted(range(len(points)), key=lambda i: -scores[i])
        best = order[:top]
        t1 = time.perf_counter()
        re_dirs = _populations(cfg, [points[i] for i in best], seeds, cfg.seed + 1, root, progress, "reeval")
        reeval = []
        for i, d in zip(best, re_dirs):
            vals = [run_metric(x, metric, k) for x in d]
            m, ci = mean_ci95(vals)
            reeval.append(Reevaluated(i, points[i], scores[i], float(m), float(ci), vals))
        reeval.sort(key=lambda r: -r.mean)
        winner = reeval[0]
        result = TuneResult(str(config), list(overrides), metric, k, len(points), cfg.sample_seed, cfg.seed, seeds, top,
                            cfg.total_steps, search_s, time.perf_counter() - t1,
                            [SearchPoint(p, s) for p, s in zip(points, scores)], reeval, winner.values)
        write_json(root / "tune.json", dataclasses.asdict(result))
        write_text(root / "best.yaml", best_fragment(cfg, winner))
        text = tune_markdown(cfg, result, dims)
        write_text(root / "tune.md", text)
        plot_dimensions(root, dims, points, scores, metric)
        print(text)
        return result


def best_fragment(cfg: TrainConfig, winner: Reevaluated) -> str:
    import yaml
    algo: dict = {}
    for key, value in winner.values.items():
        node = algo
        parts = key.split(".")[1:]
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value if not isinstance(value, float) else float(f"{value:.6g}")
    head = (f"# medoe tune {cfg.name}: the winner (mean {winner.mean:.3f} ± {winner.ci95:.3f} over "
            f"{len(winner.per_seed)} fresh seeds); merge into the config, e.g. medoe train CONFIG "
            + " ".join(f"{k}={float(f'{v:.6g}') if isinstance(v, float) else v}" for k, v in winner.values.items())
            + "\n")
    return head + yaml.safe_dump({"algo": algo}, sort_keys=False)


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def tune_markdown(cfg: TrainConfig, result: TuneResult, dims: dict) -> str:
    keys = list(dims)
    lines = [f"# medoe tune: {cfg.name}", "",
             f"{result.samples} points (sample seed {result.sample_seed}), {result.total_steps:,} steps "
             f"each, one run per point (seed {result.seed}); metric: {result.metric}"
             f"{' (mean of the last %d evaluations)' % result.k if result.metric == 'last-k' else ''}; "
             f"search {result.search_s:.0f} s, re-evaluation {result.reeval_s:.0f} s.", "",
             f"## The best {len(result.reeval)}, re-evaluated on {result.reeval_seeds} fresh seeds", "",
             "| rank | " + " | ".join(keys) + " | search | re-evaluated (mean ± 95% CI) |",
             "|---:|" + "---:|" * len(keys) + "---:|---:|"]
    for r, row in enumerate(result.reeval, 1):
        lines.append(f"| {r} | " + " | ".join(_fmt(row.values[k]) for k in keys)
                     + f" | {row.search:.3f} | {row.mean:.3f} ± {row.ci95:.3f} |")
    ranked = sorted(result.points, key=lambda p: -p.score)
    lines += ["", "## The search, best 20", "", "| rank | " + " | ".join(keys) + " | metric |",
              "|---:|" + "---:|" * len(keys) + "---:|"]
    for r, p in enumerate(ranked[:20], 1):
        lines.append(f"| {r} | " + " | ".join(_fmt(p.values[k]) for k in keys) + f" | {p.score:.3f} |")
    lines += ["", "Winner: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in result.winner.items())
              + " (best.yaml)."]
    return "\n".join(lines) + "\n"


def plot_dimensions(root: Path, dims: dict, points: list[dict], scores: list[float], metric: str) -> list[Path]:
    """One PNG per swept dimension (ties left out): every point's metric against its value."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ..core.io import save_figure
    written = []
    for key, dim in dims.items():
        if isinstance(dim, Tie):
            continue
        values = [p[key] for p in points]
        fig, ax = plt.subplots(figsize=(5, 3.5))
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            ax.scatter(values, scores, s=10, alpha=0.6)
            if isinstance(dim, Range) and dim.kind == "loguniform":
                ax.set_xscale("log")
        else:
            labels = sorted({str(v) for v in values})
            ax.scatter([labels.index(str(v)) for v in values], scores, s=10, alpha=0.6)
            ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel(key)
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = root / f"tune-{key.split('.', 1)[1].replace('.', '_')}.png"
        save_figure(fig, path)
        written.append(path)
    return written

