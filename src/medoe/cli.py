"""The ``medoe`` command line.

    medoe train CONFIG [KEY=VALUE ...] [--out DIR]     train a population of runs
    medoe train --resume RUN_DIR                        continue a killed run from its last checkpoint
    medoe config show CONFIG [KEY=VALUE ...]            print the fully resolved config
    medoe env list                                      environment ids
    medoe env describe NAME [KEY=VALUE ...]             agents, spaces, optimum and worst case
    medoe bench chainball | chainball-learning          speed and learning benchmarks
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .config import ConfigError


def _split_config_and_overrides(items: list[str]) -> tuple[str | None, list[str]]:
    if items and "=" not in items[0]:
        return items[0], items[1:]
    return None, items


def cmd_train(args) -> int:
    from .runner import Trainer, default_out_dir, load_config
    config_path, overrides = _split_config_and_overrides(args.items)
    if args.resume:
        run_dir = Path(args.resume)
        saved = run_dir / "config.yaml"
        if not saved.is_file():
            raise ConfigError(f"--resume {run_dir}: no config.yaml there; expected a run directory written by "
                              f"'medoe train'")
        cfg = load_config(config_path or saved, overrides)
        out = run_dir
    else:
        if config_path is None:
            raise ConfigError("train: expected a config file, e.g. medoe train configs/chainball/ippo.yaml "
                              "(or --resume RUN_DIR)")
        cfg = load_config(config_path, overrides)
        out = Path(args.out) if args.out else default_out_dir(cfg)
        if (out / "checkpoints").exists() and any((out / "checkpoints").iterdir()):
            raise ConfigError(f"--out {out}: holds a run already; use --resume {out} to continue it, or "
                              f"another --out")
    trainer = Trainer(cfg, out, resume=bool(args.resume), progress=args.progress)
    print(f"{'resuming' if args.resume else 'training'} {trainer.n_runs} run(s); results in {out}/", flush=True)
    try:
        summary = trainer.run()
    except KeyboardInterrupt:
        print(f"\ninterrupted; continue with: medoe train --resume {out}", file=sys.stderr)
        return 130
    final = summary["final"]
    label = "normalised return" if final["metric"] == "eval/normalised_return" else "team return"
    rate = summary["timing"]["env_steps_per_s"]
    print(f"\n{summary['runs']} run(s) of {summary['algo']} on {summary['env']}, "
          f"{summary['steps_per_run']:,} steps each: final {label} {final['mean']:.3f} ± {final['ci95']:.3f} "
          f"(95% CI over runs)")
    if rate:
        print(f"{rate:,.0f} env-steps/s in total (compile {summary['timing']['compile_s']:.1f}s)")
    print(f"results: {out}/\n  summary.json           final evaluation of every run\n"
          f"  run-*/metrics.jsonl    evaluations and training statistics over time\n"
          f"  config.yaml            the resolved config\n"
          f"  tensorboard/           tensorboard --logdir {out}/tensorboard")
    return 0


def cmd_config_show(args) -> int:
    from .config import dump_yaml
    from .runner import load_config
    config_path, overrides = _split_config_and_overrides(args.items)
    print(dump_yaml(load_config(config_path, overrides)), end="")
    return 0


def cmd_env_list(args) -> int:
    from .envs import env_ids
    for env_id, doc in env_ids().items():
        print(f"{env_id:20s} {doc}")
    return 0


def cmd_env_describe(args) -> int:
    import numpy as np
    from .config import apply_overrides
    from .envs import env_config, make_env
    cfg = env_config(args.name, apply_overrides({}, args.overrides))
    env = make_env(cfg)
    print(f"{cfg.id}")
    print(f"  agents:        {', '.join(env.agents)}")
    bounds = (env.obs_low, env.obs_high)
    print(f"  observation:   Box({bounds[0]}, {bounds[1]}, ({env.obs_dim},), float32) per agent"
          f"{' (one-hot)' if env.one_hot_obs else ''}")
    print(f"  global state:  ({env.state_dim},)")
    print(f"  actions:       Discrete({env.n_actions}) per agent")
    print(f"  episode limit: {env.max_steps} steps")
    for key, value in env.describe().items():
        if isinstance(value, list) and value and isinstance(value[0], str):
            print(f"  {key}:")
            for line in value:
                print(f"    {line}")
        else:
            print(f"  {key}: {value}")
    if args.export_table:
        table = getattr(env, "table", None)
        if table is None:
            raise ConfigError(f"--export-table: {cfg.id} has no transition table")
        path = Path(args.export_table)
        from .io import atomic_write
        import io
        buf = io.BytesIO()
        np.save(buf, np.asarray(table, np.float64))
        atomic_write(path, buf.getvalue())
        print(f"wrote the forward-probability table, shape {tuple(table.shape)} indexed "
              f"[location 0..{table.shape[0] - 1}, a_1, ..., a_{table.ndim - 1}], to {path}")
    return 0


def cmd_bench(args) -> int:
    from . import bench
    if args.which == "chainball":
        pops = [int(p) for p in args.populations.split(",")]
        bench.chainball_speed(pops, steps_per_run=args.steps, out=args.out)
    else:
        bench.chainball_learning(out=args.out, quick=args.quick)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="medoe", description="Sub-task curricula and MEDoE for cooperative "
                                     "multi-agent RL (Fosong et al., AAMAS 2024), in JAX.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("train", help="train a population of runs", description=(
        "Train every (sweep point, seed) run of CONFIG together. Overrides are dotted KEY=VALUE pairs, "
        "e.g. algo.lr_actor=0.01 seeds=16. Results go to out_dir/name/<date-time> unless --out is given."))
    p.add_argument("items", nargs="*", metavar="CONFIG [KEY=VALUE ...]", help="config file, then overrides")
    p.add_argument("--out", help="output directory (default: out_dir/name/<date-time>)")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its last checkpoint")
    p.add_argument("--progress", choices=["auto", "bar", "lines", "off"], help="progress display (log.progress)")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("config", help="inspect configs", description="Inspect configs.")
    csub = p.add_subparsers(dest="config_command", metavar="SUBCOMMAND", required=True)
    q = csub.add_parser("show", help="print the resolved config", description=(
        "Print CONFIG with the overrides applied and every default filled in, as it would be saved."))
    q.add_argument("items", nargs="*", metavar="CONFIG [KEY=VALUE ...]")
    q.set_defaults(func=cmd_config_show)

    p = sub.add_parser("env", help="list and describe environments", description="Environments.")
    esub = p.add_subparsers(dest="env_command", metavar="SUBCOMMAND", required=True)
    q = esub.add_parser("list", help="environment ids", description="List the environment ids.")
    q.set_defaults(func=cmd_env_list)
    q = esub.add_parser("describe", help="agents, spaces, optimum", description=(
        "Print an environment's agents, spaces and episode length; for Chainball also the exact optimum and "
        "worst case and the optimal joint action per state. Overrides are KEY=VALUE on the env's fields."))
    q.add_argument("name", help="environment id (see 'medoe env list')")
    q.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    q.add_argument("--export-table", metavar="FILE.npy", help="write the forward-probability table")
    q.set_defaults(func=cmd_env_describe)

    p = sub.add_parser("bench", help="speed and learning benchmarks", description=(
        "chainball: env-steps/s of tabular IPPO populations; chainball-learning: IPPO on the Att/Def drills "
        "and IPPO/MAPPO from scratch on the target, with final normalised returns."))
    p.add_argument("which", choices=["chainball", "chainball-learning"])
    p.add_argument("--populations", default="1,16,48,256", help="chainball: population sizes (default 1,16,48,256)")
    p.add_argument("--steps", type=int, default=None, help="chainball: env steps per run (default: by size)")
    p.add_argument("--quick", action="store_true", help="chainball-learning: fewer seeds and steps")
    p.add_argument("--out", default=None, help="where the benchmark's runs go (default: a temporary folder)")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as err:
        print(f"medoe: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("medoe: interrupted; continue with --resume RUN_DIR", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
