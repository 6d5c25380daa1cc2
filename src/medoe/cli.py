"""The ``medoe`` command line.

    medoe train CONFIG [KEY=VALUE ...] [--out DIR]     train a population of runs
    medoe train --resume RUN_DIR                        continue a killed run from its last checkpoint
    medoe config show CONFIG [KEY=VALUE ...]            print the fully resolved config
    medoe env list                                      environment ids
    medoe env describe NAME [KEY=VALUE ...]             agents, spaces, optimum and worst case
    medoe curriculum run FILE [KEY=VALUE ...] [--plan]  sources -> zoo -> DoE -> fine-tune arms -> baselines
    medoe zoo ls | show TEAM | verify [TEAM] | rm TEAM   the agent zoo (--zoo DIR, default ./zoo)
    medoe doe show TEAM                                  D(o) per state and agent of a target team's classifiers
    medoe forgetting RUN_DIR ... [--env KEY=VALUE ...]  fine-tuned agents back in their source tasks (Figure 4)
    medoe analyse equilibrium RUN_DIR [--eps 0.05]       Chainball: Table 1 and exact returns of the final policies
    medoe render TARGET [--run K] [--episodes N]         a GIF (and MP4) of a trained team (a run folder or zoo team)
    medoe tune CONFIG [KEY=VALUE ...] [--samples N]      random search over one population, best re-evaluated
    medoe reproduce ENV [--budget paper|quick] [--out DIR] everything the paper shows for ENV, then the report
    medoe report DIR                                     figures, tables and the claims ledger from results on disk
    medoe bench WHICH [KEY=VALUE ...]                   speed and learning benchmarks (medoe bench --help: WHICH)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .cli_parse import (Parser, check_outputs, executor_args, group, out_and_progress, parse,
                        sigterm_as_ctrl_c, log_args, log_overrides, config_items, split_config, train_config)
from .core.config import ConfigError
from .core.io import WriteError


def cmd_train(args) -> int:
    """Train every (sweep point, seed) run of CONFIG together. Overrides are dotted KEY=VALUE pairs, e.g.
    algo.lr_actor=0.01 seeds=16, before or after the options. Results go to out_dir/name/<date-time> unless
    --out is given."""
    from .train.trainers import make_trainer
    cfg, out = train_config(args)
    from .core.records import run_folder_listing
    from .curriculum import plot_population
    from .curriculum.tasks import check_zoo_free, save_trained
    if args.zoo:                                  # refused before any training, so nothing is lost
        check_zoo_free(args.zoo, cfg)
    trainer = make_trainer(cfg, out, resume=bool(args.resume), progress=args.progress,   # the host loop for a host env
                           artefacts=lambda folder, summary: [plot_population(folder, summary)],
                           keep_experience=bool(args.zoo))
    print(f"{'resuming' if args.resume else 'training'} {trainer.n_runs} run(s); results in {out}/", flush=True)
    try:
        summary = trainer.run()
    except KeyboardInterrupt:
        from .core.signals import stop_exit_code, stop_signal_name
        print(f"\nstopped by {stop_signal_name()}; continue with: medoe train --resume {out}", file=sys.stderr)
        return stop_exit_code()
    if args.zoo:
        print(save_trained(trainer, summary, args.zoo, out))
    print("\n" + "\n".join(summary.describe()))
    print(run_folder_listing(out, cfg.log.tensorboard))
    return 0


def cmd_config_show(args) -> int:
    from .core.config import dump_yaml
    from .train.config import load_config
    config_path, overrides = split_config(args.items)
    print(dump_yaml(load_config(config_path, overrides)), end="")
    return 0


def cmd_env_list(args) -> int:
    from .envs import env_ids
    for env_id, doc in env_ids().items():
        print(f"{env_id:24s} {doc}")
    return 0


def cmd_env_describe(args) -> int:
    """Print an environment's agents, spaces and episode length; for Chainball also the exact optimum and
    worst case and the optimal joint action per state. Overrides are KEY=VALUE on the env's fields."""
    from .core.config import apply_overrides
    from .envs import describe, env_config, export_table, make_env
    cfg = env_config(args.name, apply_overrides({}, args.overrides))
    env = make_env(cfg)
    print("\n".join(describe(env, cfg.id)))
    if args.export_table:
        print(export_table(env, cfg.id, args.export_table))
    return 0


def cmd_curriculum_run(args) -> int:
    """Train the source teams into the zoo, combine them, train DoE classifiers, fine-tune every arm, run
    the baselines. Stages already done for the same config are skipped; an interrupted stage resumes."""
    from .curriculum import Curriculum, arm_table_lines, load_curriculum
    tracking = log_overrides(args, args.overrides)
    given = {"zoo": args.zoo, "out_dir": args.out_dir, "executor.kind": args.executor, "executor.address": args.address}
    cfg, base = load_curriculum(args.file, args.overrides, settings={k: v for k, v in given.items() if v},
                                task_overrides=tracking)        # final when validated: nothing changes it after
    if args.plan:
        from .studies.reproduce import print_plan
        print_plan([(cfg.name, cfg, base, False)], estimate=args.estimate)
        return 0
    record = Curriculum(cfg, base, progress=args.progress).run()
    print(f"\ncurriculum {cfg.name}: results in {cfg.out_dir}/{cfg.name}/ (curriculum.json)")
    print("\n".join(arm_table_lines(record)))
    return 0


def cmd_zoo(args) -> int:
    from . import zoo as zoo_lib
    root = Path(args.zoo)
    if args.zoo_command == "ls":
        print("\n".join(zoo_lib.listing(root)))
    elif args.zoo_command == "show":
        print(zoo_lib.describe(root, args.team))
    elif args.zoo_command == "verify":
        return 0 if zoo_lib.verify_zoo(root, args.team) else 1
    elif args.zoo_command == "rm":
        print(f"removed {zoo_lib.remove(root, args.team)}")
    else:
        raise AssertionError(args.zoo_command)
    return 0


def cmd_forgetting(args) -> int:
    """For each fine-tuning stage directory (written with checkpoint.snapshots > 0), evaluate every run's
    snapshots with each source team's agents back in its source task, and plot source-task normalised return
    against fine-tuning steps per arm."""
    from .analysis.forgetting import forgetting
    result = forgetting(args.run_dirs, zoo=args.zoo, episodes=args.episodes, env_overrides=args.env or [],
                        out=args.out, greedy=args.greedy)
    out = Path(args.out or args.run_dirs[0])
    for label, arms in result["curves"].items():
        print(f"source task {label}:")
        for arm, c in arms.items():
            print(f"  {arm:12s} start {c['mean'][0]:.3f}  min {min(c['mean']):.3f}  end {c['mean'][-1]:.3f} "
                  f"± {c['ci95'][-1]:.3f}  ({c['runs']} runs)")
    print(f"results: {out / 'forgetting.json'}, plot: {out / 'forgetting.png'}")
    return 0


def cmd_doe_show(args) -> int:
    from . import zoo as zoo_lib
    print("\n".join(zoo_lib.doe_table(args.zoo, args.team)))
    return 0


def cmd_analyse_equilibrium(args) -> int:
    """For a Chainball population with tabular actors (a fine-tuning stage, a from-scratch run, or every
    such population of a curriculum's results folder): per arm and state, the % of runs whose most likely
    joint action is sub-optimal and of those the % that are (eps-)Nash equilibria of the state's stage game
    (paper Table 1, beside the paper's rows), and each run's exact expected return at its evaluation
    temperature, at T = 1 and greedily (and over training, from snapshots). Writes equilibrium.json and
    equilibrium.md."""
    from .analysis.equilibrium import analyse_any
    for result in analyse_any(args.run_dir, eps=args.eps):
        print((Path(result.run_dir) / "equilibrium.md").read_text())
        print(f"written: {Path(result.run_dir) / 'equilibrium.json'}, {Path(result.run_dir) / 'equilibrium.md'}\n")
    return 0


def cmd_reproduce(args) -> int:
    """Runs, from the shipped files, the curriculum (sources, classifiers, every arm over every pairing and
    seed, the from-scratch baselines), the ablation grid (8 cells), the forgetting study (overcooked) and
    the report (with Table 1 on chainball) into --out. Resumable: finished stages are skipped. --budget
    paper: the files as written; another NAME: a budgets: entry of configs/ENV/curriculum.yaml (each has
    quick, a preset for a 2-core laptop CPU)."""
    from .studies.reproduce import reproduce
    reproduce(args.env, budget=args.budget, out=args.out, progress=args.progress, estimate=args.estimate,
              plan_only=args.plan, executor=args.executor, address=args.address, device=args.device,
              tracking=log_overrides(args))
    return 0


def cmd_report(args) -> int:
    """From every curriculum.json under DIR: results.csv (one row per run x evaluation), report.md with
    figure3.png (learning curves), figure5-ENV.png (ablations), figure4.png (forgetting), Table 1
    (chainball), per-arm summaries (final, AUC, steps to the level, wall time), the IQM over environments
    (rliable, the report extra) and the claims ledger (medoe/data/paper.yaml) with a verdict per claim."""
    from .analysis.report import report
    from .analysis.report.rows import check_results_folder
    check_results_folder(args.dir)
    print(f"medoe report: reading the evaluations under {args.dir}, then writing report.md with its figures"
          + ("" if args.no_render else ", and two episode GIFs") + " (seconds to a minute)...", flush=True)
    print(report(args.dir, render_episodes=not args.no_render).claims_line(args.dir))
    return 0


def cmd_export(args) -> int:
    """A study's evaluations in the field's formats: --format marl-eval, the JSON InstaDeep's marl-eval reads
    (env / target / arm / run_K / step_K with step_count = N_tot; each evaluation's mean as a one-value list), or
    csv-long, a tidy table (one row per evaluation and metric) for pandas or seaborn. Reads what medoe report
    reads: the folder's curricula, or a shipped results.csv alone."""
    from .analysis.export import export
    path = export(args.dir, args.format, args.out, [a for a in (args.arms or "").split(",") if a])
    print(f"{path}: {args.format}")
    return 0


def cmd_tune(args) -> int:
    """Random search as the paper tuned: the config's sweep (loguniform(lo, hi), uniform(lo, hi),
    choice([...]), ties such as '2 * algo.lr_actor', or grid lists) gives the points, one run each; fields
    that change the compiled program (PPO epochs, network sizes) get one population per value. The best
    --top points run again on --seeds fresh seeds; the winner is the best mean. Writes tune.json, tune.md,
    best.yaml (a config fragment) and tune-<field>.png per dimension. Resumable: a rerun skips finished
    populations."""
    from .studies.tune import tune
    config_path, overrides = config_items(args, "tune: expected a config file with a sweep, e.g. medoe tune "
                                                "configs/chainball/tune-att.yaml")
    tune(config_path, overrides, out=args.out, samples=args.samples, metric=args.metric, k=args.last_k,
         seeds=args.seeds, top=args.top, progress=args.progress)
    return 0


def cmd_bench(args) -> int:
    from .studies.benches import BENCHES, check_overrides
    BENCHES[check_overrides(args)](args)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="medoe", description="Sub-task curricula and MEDoE for cooperative "
                                     "multi-agent RL (Fosong et al., AAMAS 2024), in JAX.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in (_add_train, _add_config, _add_env, _add_curriculum, _add_zoo, _add_doe, _add_forgetting, _add_analyse,
                _add_render, _add_reproduce, _add_report, _add_export, _add_tune, _add_bench):
        add(sub)
    return parser


def _add_train(sub) -> None:
    p = sub.add_parser("train", help="train a population of runs", description=cmd_train.__doc__)
    p.add_argument("items", nargs="*", metavar="CONFIG [KEY=VALUE ...]", help="config file, then overrides")
    p.add_argument("--out", help="output directory (default: out_dir/name/<date-time>)")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its last checkpoint")
    p.add_argument("--progress", choices=["auto", "bar", "lines", "off"], help="progress display (log.progress)")
    p.add_argument("--force", action="store_true", help="run a population whose estimated memory exceeds what "
                   "is available (memory_guard=false)")
    p.add_argument("--zoo", metavar="DIR", help="then store every run's team in the agent zoo DIR, as a curriculum's "
                   "source stage does (weights, config, experience buffer, evaluation), named NAME-run-KKK")
    log_args(p)
    p.set_defaults(func=cmd_train)


def _add_config(sub) -> None:
    csub = group(sub, "config", "inspect configs", "Inspect configs.")
    q = csub.add_parser("show", help="print the resolved config", description=(
        "Print CONFIG with the overrides applied and every default filled in, as it would be saved."))
    q.add_argument("items", nargs="*", metavar="CONFIG [KEY=VALUE ...]")
    q.set_defaults(func=cmd_config_show)


def _add_env(sub) -> None:
    esub = group(sub, "env", "list and describe environments", "Environments.")
    q = esub.add_parser("list", help="environment ids", description="List the environment ids.")
    q.set_defaults(func=cmd_env_list)
    q = esub.add_parser("describe", help="agents, spaces, optimum", description=cmd_env_describe.__doc__)
    q.add_argument("name", help="environment id (see 'medoe env list')")
    q.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    q.add_argument("--export-table", metavar="FILE.npy", help="write the forward-probability table")
    q.set_defaults(func=cmd_env_describe)


def _add_curriculum(sub) -> None:
    csub = group(sub, "curriculum", "run sub-task curricula", "Sub-task curricula.")
    q = csub.add_parser("run", help="run every stage of a curriculum", description=cmd_curriculum_run.__doc__)
    q.add_argument("file", help="curriculum YAML, e.g. configs/chainball/curriculum.yaml")
    q.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="e.g. finetune.seeds=1")
    q.add_argument("--zoo", help="zoo folder (default: the file's zoo:, ./zoo)")
    q.add_argument("--out-dir", help="results folder (default: the file's out_dir:, ./runs)")
    executor_args(q, "the file's executor.kind, local")
    q.add_argument("--progress", choices=["auto", "bar", "lines", "off"])
    q.add_argument("--plan", action="store_true", help="print the stages, runs, env steps and estimated time "
                   "(stages already done: skipped), then stop")
    q.add_argument("--no-estimate", dest="estimate", action="store_false",
                   help="--plan without the calibration (which takes up to MEDOE_CALIBRATION_S, 30 s)")
    log_args(q)
    q.set_defaults(func=cmd_curriculum_run)


def _add_zoo(sub) -> None:
    zsub = group(sub, "zoo", "list, show, verify and remove zoo teams", "The agent zoo.", zoo_option=True)
    zsub.add_parser("ls", help="every entry").set_defaults(func=cmd_zoo)
    q = zsub.add_parser("show", help="one entry's manifest")
    q.add_argument("team", help="task/name or name")
    q.set_defaults(func=cmd_zoo)
    q = zsub.add_parser("verify", help="check files against the manifests' checksums; report unfinished entries")
    q.add_argument("team", nargs="?", help="one entry (default: all)")
    q.set_defaults(func=cmd_zoo)
    q = zsub.add_parser("rm", help="remove one entry")
    q.add_argument("team")
    q.set_defaults(func=cmd_zoo)


def _add_doe(sub) -> None:
    dsub = group(sub, "doe", "inspect DoE classifiers", "DoE classifiers.", zoo_option=True)
    q = dsub.add_parser("show", help="D(o) per state and agent (tabular tasks)")
    q.add_argument("team", help="a classifier entry, e.g. chainball-11/combined/<team>.doe-<hash>")
    q.set_defaults(func=cmd_doe_show)


def _add_forgetting(sub) -> None:
    p = sub.add_parser("forgetting", help="evaluate fine-tuning snapshots back in the source tasks",
                       description=cmd_forgetting.__doc__)
    p.add_argument("run_dirs", nargs="+", help="fine-tuning stage directories (runs/<curriculum>/<stage>-<hash>)")
    p.add_argument("--zoo", default="zoo", help="zoo folder holding the source teams (default ./zoo)")
    p.add_argument("--episodes", type=int, default=100, help="evaluation episodes per snapshot and run")
    p.add_argument("--env", action="append", metavar="KEY=VALUE",
                   help="override a field of every source task's env (repeatable), e.g. spawn=deterministic")
    p.add_argument("--greedy", action="store_true", help="act greedily instead of sampling")
    p.add_argument("--out", default=None, help="where forgetting.json/.png go (default: the first RUN_DIR)")
    p.set_defaults(func=cmd_forgetting)


def _add_analyse(sub) -> None:
    asub = group(sub, "analyse", "analyses of finished runs", "Analyses of finished runs.")
    q = asub.add_parser("equilibrium", help="Chainball: the paper's equilibrium table and exact returns",
                        description=cmd_analyse_equilibrium.__doc__)
    q.add_argument("run_dir", help="a run directory (population.json) or a curriculum's results (curriculum.json)")
    q.add_argument("--eps", type=float, default=0.05, help="epsilon of the eps-Nash row, in forward probability")
    q.set_defaults(func=cmd_analyse_equilibrium)


def cmd_render(args) -> int:
    """Play a trained team and write an animated GIF, a frame per step: TARGET is a run folder (with --run K)
    or a zoo team's folder (ZOO/TASK/TEAM). The episodes are those its evaluation plays with --seed; each frame
    shows the step, the team's reward so far and every agent's action (Chainball: the chain, the ball, the
    kick-off and whether the joint action is the state's optimum; Overcooked: the kitchen, cooks and items;
    VMAS football: the pitch, both teams by role and the ball; a PettingZoo env: its own rgb_array picture).
    An MP4 is written beside the GIF where medoe[video] (imageio-ffmpeg) is installed."""
    import time
    from .render import render
    t0 = time.perf_counter()
    done = render(args.target, run=args.run, episodes=args.episodes, seed=args.seed,
                  greedy=True if args.greedy else None, out=args.out, mp4=args.mp4)
    also = f" and {done.mp4}" if done.mp4 else ""
    print(f"{done.gif}{also}: {len(done.frames)} frames of {args.episodes} episode(s) in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


def _add_render(sub) -> None:
    p = sub.add_parser("render", help="an animated GIF of a trained team playing", description=cmd_render.__doc__)
    p.add_argument("target", help="a run folder, or a zoo team's folder (ZOO/TASK/TEAM)")
    p.add_argument("--run", type=int, default=0, help="which run of the population (default 0)")
    p.add_argument("--episodes", type=int, default=1, help="episodes to play (default 1)")
    p.add_argument("--seed", type=int, default=0, help="the evaluation key's seed (default 0)")
    p.add_argument("--greedy", action="store_true", help="act greedily (default: as the run evaluates)")
    p.add_argument("--out", default=None, help="the GIF, a .gif path (default: a run folder's "
                   "TARGET/render-runK-seedS.gif; a zoo team's render-TASK-TEAM-seedS.gif here)")
    p.add_argument("--mp4", action=argparse.BooleanOptionalAction, default=None,
                   help="also write an MP4 beside the GIF (default: where medoe[video] is installed)")
    p.set_defaults(func=cmd_render)


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="run everything the paper shows for one environment, then the report",
                       description=cmd_reproduce.__doc__)
    p.add_argument("env", choices=["chainball", "overcooked", "football"])
    p.add_argument("--budget", default="paper", help="paper (default), or a budgets: name of the curriculum file "
                   "(quick in every shipped one); checked before any work")
    out_and_progress(p, "output folder (default reproduce/ENV-BUDGET)")
    p.add_argument("--plan", action="store_true", help="print the work and its estimated time (stages already "
                   "done: skipped), then stop")
    p.add_argument("--device", choices=["cpu", "gpu", "auto"], default=None, help="where every stage trains "
                   "(and the plan is calibrated): task_overrides=[device=...]; default: the files' own (cpu)")
    executor_args(p, "local")
    p.add_argument("--no-estimate", dest="estimate", action="store_false",
                   help="skip the start's calibration (at most about MEDOE_CALIBRATION_S, 30 s; kept for reruns)")
    log_args(p)
    p.set_defaults(func=cmd_reproduce)


def _add_report(sub) -> None:
    p = sub.add_parser("report", help="figures, tables and the claims ledger from results on disk",
                       description=cmd_report.__doc__)
    p.add_argument("dir", help="a results folder (e.g. OUT/runs of medoe reproduce, or a curriculum's out_dir)")
    p.add_argument("--no-render", action="store_true", help="skip the episode GIFs (one MEDoE and one Naive STC "
                   "team per environment)")
    p.set_defaults(func=cmd_report)


def _add_export(sub) -> None:
    from .analysis.export import FORMATS
    p = sub.add_parser("export", help="a study's evaluations as marl-eval JSON or a tidy CSV",
                       description=cmd_export.__doc__)
    p.add_argument("dir", help="a results folder (as medoe report takes), or a shipped study's folder")
    p.add_argument("--format", required=True, choices=list(FORMATS), help="marl-eval (JSON) or csv-long")
    p.add_argument("--out", default=None, help="the folder to write marl-eval.json or results-long.csv into "
                   "(default: DIR)")
    p.add_argument("--arms", default=None, help="only these arms, comma-separated (e.g. naive,bp,medoe: marl-eval's "
                   "rliable matrices want every algorithm with the same runs and steps)")
    p.set_defaults(func=cmd_export)


def _add_tune(sub) -> None:
    p = sub.add_parser("tune", help="random search over one population (the paper's tuning protocol)",
                       description=cmd_tune.__doc__)
    p.add_argument("items", nargs="+", metavar="CONFIG [KEY=VALUE ...]", help="config file with a sweep, then "
                   "overrides")
    p.add_argument("--samples", type=int, default=None, help="points to draw (default: the config's samples)")
    p.add_argument("--metric", default="last-k", choices=["final", "auc", "last-k"],
                   help="score of a run: last evaluation, mean over all evaluations, or mean of the last --last-k")
    p.add_argument("--last-k", type=int, default=5, help="evaluations averaged by --metric last-k (default 5)")
    p.add_argument("--seeds", type=int, default=3, help="fresh seeds per re-evaluated point (default 3)")
    p.add_argument("--top", type=int, default=5, help="points re-evaluated (default 5)")
    out_and_progress(p, "output folder (default out_dir/tune-NAME)")
    log_args(p)
    p.set_defaults(func=cmd_tune)


def _add_bench(sub) -> None:
    from .studies.benches import DESCRIPTION, add_arguments
    p = sub.add_parser("bench", help="speed and learning benchmarks", description=DESCRIPTION)
    add_arguments(p)
    p.set_defaults(func=cmd_bench)


def main(argv: list[str] | None = None) -> int:
    from .core.signals import forget_stop_signal
    forget_stop_signal()                     # this command's stop, not an earlier one's in the same process
    parser = build_parser()
    previous_sigterm = sigterm_as_ctrl_c()
    try:
        args = parse(parser, argv)
        check_outputs(args)
        return args.func(args)
    except ConfigError as err:
        print(f"medoe: error: {err}", file=sys.stderr)
        return 2
    except RuntimeError as err:
        from .zoo import ZooError
        if not isinstance(err, ZooError):
            raise
        print(f"medoe: zoo error: {err}", file=sys.stderr)
        return 2
    except WriteError as err:                # a full disk, say: the files before it are whole
        print(f"medoe: error: {err}; what was written before it is whole: free the space (or fix the cause) "
              f"and run the same command again to continue", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        from .core.signals import stop_exit_code, stop_signal_name
        print(f"medoe: stopped by {stop_signal_name()}; finished work is kept: run the same command again to "
              f"continue (a run: medoe train --resume RUN_DIR)", file=sys.stderr)
        return stop_exit_code()
    finally:
        if previous_sigterm is not None:
            import signal
            signal.signal(signal.SIGTERM, previous_sigterm)


if __name__ == "__main__":
    sys.exit(main())
