"""The forgetting study (paper Figure 4): how well fine-tuned agents still do their source sub-task.

A fine-tuning stage run with ``checkpoint.snapshots`` keeps every run's acting parameters at evenly spaced
points of training (``snapshots/update-N.npz``, 100 = every 1%, plus the start). ``medoe forgetting RUN_DIR``
takes each snapshot, puts every source team's agents -- now fine-tuned -- back into their source task (the
task config stored with the source team in the zoo, optionally overridden, e.g. a deterministic spawn) and
evaluates them there, per run. It writes ``forgetting.json`` and ``forgetting.png``: source-task normalised
return against fine-tuning steps, one panel per source task, one curve per arm (mean and 95% CI over runs).
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import zoo as zoo_lib
from ..core.config import ConfigError, apply_overrides, from_dict
from ..algos import FineTunePieces, make_algo, run_eval_temperatures
from ..algos.medoe import classifier_form
from ..core.curves import mean_curve
from ..core.io import read_tree, save_figure, write_json
from ..core.records import read_population, read_stage
from ..train.config import TrainConfig, load_config
from ..envs.build import build_env


def _snapshots(run_dir: Path) -> list[tuple[int, Path]]:
    paths = sorted((run_dir / "snapshots").glob("update-*.npz"))
    if not paths:
        raise ConfigError(f"{run_dir}: no snapshots; fine-tune with checkpoint.snapshots > 0 (e.g. 100) to study "
                          f"forgetting")
    return [(int(p.stem.split("-")[1]), p) for p in paths]


def _load_actor(path: Path) -> dict:
    return read_tree(path)[0]["actor"]


def _as_lists(tree):
    """Nested dicts whose keys are list indices ("layers" -> {"0": ...}) back to lists."""
    if isinstance(tree, dict):
        if tree and all(k.isdigit() for k in tree):
            return [_as_lists(tree[str(i)]) for i in range(len(tree))]
        return {k: _as_lists(v) for k, v in tree.items()}
    return tree


def source_task(zoo: Path, ref: str, env_overrides: list[str]) -> TrainConfig:
    """The train config a zoo team was trained with, its env section overridden by ``env_overrides``."""
    manifest = zoo_lib.read_manifest(zoo / ref)
    data = manifest["train_config"]
    return from_dict(TrainConfig, apply_overrides(data, [f"env.{o}" for o in env_overrides]))


def _partner_actors(zoo: Path, members: list[dict], agents, mapping: dict, algo):
    """The source agents that did not go into the target team, which play beside the fine-tuned ones as they
    were: per run (its team ``members[r]``), their zoo actors ``[R, n_src, ...]``, zeros where the fine-tuned
    agents go; None when every source agent was fine-tuned."""
    partners = [a for a in agents if a not in mapping]
    if not partners:
        return None
    template = algo.actor.init(jax.random.PRNGKey(0))
    critic_template = algo.critic.init(jax.random.PRNGKey(0))
    teams = {}
    for m in members:
        if m["ref"] not in teams:
            loaded = zoo_lib.load_team(zoo, m["ref"], {a: (template, critic_template) for a in partners})
            teams[m["ref"]] = loaded.agents
    return jax.tree_util.tree_map(
        lambda *xs: np.stack(xs),
        *[jax.tree_util.tree_map(lambda *ys: np.stack(ys),
                                 *[teams[m["ref"]][a].actor if a in partners
                                   else jax.tree_util.tree_map(np.zeros_like, template)
                                   for a in agents]) for m in members])


def forgetting(run_dirs: list[str | Path], zoo: str | Path = "zoo", episodes: int = 100,
               env_overrides: list[str] = (), out: str | Path | None = None, greedy: bool = False,
               log=print) -> dict:
    zoo = Path(zoo)
    curves: dict = {}          # (source task label, arm) -> {"steps": [...], "values": [[per run] per step]}
    for run_dir in map(Path, run_dirs):
        stage_path = run_dir / "stage.json"
        if not stage_path.is_file():
            raise ConfigError(f"{run_dir}: not a fine-tuning stage (no stage.json); pass the directory of a "
                              f"curriculum's fine-tuning stage")
        stage = read_stage(stage_path)
        if stage.team_mappings is None:
            raise ConfigError(f"{stage_path}: written by an older medoe without team_mappings; rerun the stage")
        cfg = load_config(run_dir / "config.yaml")
        population = read_population(run_dir)
        runs = population.runs
        target_agents = list(build_env(cfg).agents)
        snapshots = _snapshots(run_dir)
        steps_per_update = population.steps_per_update
        # the temperature each run's learned policy is evaluated at: the trainer's own rule
        target = make_algo(cfg.algo, build_env(cfg), pieces=FineTunePieces(doe=classifier_form(cfg.algo.actor.kind))
                           if stage.classifiers else None)
        temps = run_eval_temperatures(target, cfg.eval.temperature, [r.hyper for r in runs])
        n_sources = len(stage.team_mappings[0])
        for g in range(n_sources):
            members = [stage.team_mappings[stage.teams.index(r.team)][g] for r in runs]
            src_cfg = source_task(zoo, members[0]["ref"], list(env_overrides))
            env = build_env(src_cfg)
            mapping = members[0]["mapping"]
            if any(m["mapping"] != mapping for m in members):
                raise ConfigError(f"{run_dir}: source {g} maps agents differently across teams")
            algo = make_algo(src_cfg.algo, env)
            # a source agent that did not go into the target team plays beside the fine-tuned ones as it was
            partner_actor = _partner_actors(zoo, members, env.agents, mapping, algo)
            is_tuned = np.array([a in mapping for a in env.agents])
            index = np.array([target_agents.index(mapping[a]) if a in mapping else 0 for a in env.agents])
            hp = algo.default_hyper()
            label = f"{src_cfg.env.id} ({', '.join(mapping[a] for a in env.agents if a in mapping)})"
            bounds = env.return_bounds()

            @jax.jit
            def evaluate(actor, keys, temperatures):
                return jax.vmap(lambda p, k, t: algo.evaluate(p, hp, k, episodes, greedy, t))(actor, keys, temperatures)

            keys = jax.vmap(lambda s: jax.random.fold_in(jax.random.PRNGKey(s), 11))(
                jnp.array([r.seed for r in runs], jnp.uint32))
            values = []
            for update, path in snapshots:
                actor = _as_lists(_load_actor(path))
                actor = jax.tree_util.tree_map(lambda x: x[: len(runs)][:, index], actor)
                if partner_actor is not None:
                    mask = is_tuned.reshape((1, -1))
                    actor = jax.tree_util.tree_map(
                        lambda x, p: np.where(mask.reshape(mask.shape + (1,) * (x.ndim - 2)), x, p),
                        actor, partner_actor)
                returns = np.asarray(evaluate(actor, keys, jnp.asarray(temps, jnp.float32)))   # [R, E, n]
                team = returns.sum(axis=-1).mean(axis=-1)
                values.append((team - bounds[0]) / (bounds[1] - bounds[0]) if bounds else team)
            values = np.array(values)                                       # [snapshots, R]
            steps = [u * steps_per_update for u, _ in snapshots]
            for arm in sorted({r.arm for r in runs}):
                cols = [i for i, r in enumerate(runs) if r.arm == arm]
                entry = curves.setdefault(label, {}).setdefault(arm, {"steps": steps, "values": []})
                entry["values"] = [list(map(float, v[cols])) for v in values] if not entry["values"] else \
                    [a + list(map(float, v[cols])) for a, v in zip(entry["values"], values)]
            log(f"{run_dir.name}: {label}: {len(snapshots)} snapshots x {len(runs)} runs evaluated")
    result = {"metric": "normalised source-task return", "episodes": episodes, "env_overrides": list(env_overrides),
              "curves": {}}
    for label, arms in curves.items():
        result["curves"][label] = {}
        for arm, entry in arms.items():
            mean, ci = mean_curve(np.asarray(entry["values"]).T)          # [runs, snapshots]
            result["curves"][label][arm] = {"steps": entry["steps"], "mean": [float(m) for m in mean],
                                            "ci95": [float(c) for c in ci], "runs": len(entry["values"][0]),
                                            "first": entry["values"][0], "last": entry["values"][-1]}
    out = Path(out) if out is not None else Path(run_dirs[0])
    write_json(out / "forgetting.json", result)
    plot(result, out / "forgetting.png")
    return result


def plot(result: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = list(result["curves"])
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4), squeeze=False)
    for ax, label in zip(axes[0], panels):
        for arm, c in result["curves"][label].items():
            steps, m, ci = np.array(c["steps"]), np.array(c["mean"]), np.array(c["ci95"])
            ax.plot(steps, m, label=f"{arm} ({c['runs']} runs)")
            ax.fill_between(steps, m - ci, m + ci, alpha=0.2)
        ax.set_title(f"source task: {label}", fontsize=10)
        ax.set_xlabel("fine-tuning env steps")
        ax.set_ylabel(result["metric"])
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
