"""``medoe bench WHICH``: the table of benchmarks (``BENCHES``: name -> the function that runs it from the
command's options), their options (``add_arguments``) and the check of their overrides (``check_overrides``).
Each entry imports its study when it runs, so that building the command line imports no JAX."""

from __future__ import annotations

from typing import Callable

from ..core.config import ConfigError

DESCRIPTION = """chainball: env-steps/s of tabular IPPO populations; chainball-learning: IPPO on the Att/Def drills
    and IPPO/MAPPO from scratch on the target, with final normalised returns; chainball-curriculum: the
    paper's Chainball study (zoo, Naive STC, STC + BP, MEDoE, IPPO, MAPPO and QMIX from scratch);
    chainball-identify: the identification of the unpublished drill tables (configs/chainball/identify.yaml;
    KEY=VALUE overrides of that file, --quick a smoke run); chainball-switches: the study in the paper and
    the reference profile and with each reference switch alone (--table-seeds), the paired difference per
    switch and arm; qmix: QMIX from scratch on a target (--env), final normalised return and env-steps/s;
    football: VMAS football raw env-steps/s of the jax backend, the vmas backend and (--fork DIR) the paper's
    fork at 1024/4096 envs, training env-steps/s at P = 4 (--host: the vmas backend's host loop too), the
    paper's learner's share of the matmul rate, compile times; overcooked: raw env-steps/s at 1/32/1024/4096/8192
    envs (--envs) and MLP IPPO training env-steps/s at P = 1, 4, 16 runs (--populations, --steps per run);
    overcooked-curriculum,
    football-curriculum: the paper's Overcooked / VMAS football study, per arm the normalised return over
    training (--quick: the presets that run on a laptop CPU in about an hour); parity: IPPO at JaxMARL's
    published IPPO settings, MAPPO and QMIX on MPE simple spread and Overcooked cramped_room (--tasks,
    --learners; KEY=VALUE overrides of every config, e.g. total_steps=2000000), team return at 1M/2M/5M steps
    and env-steps/s."""

#: the benchmarks that take KEY=VALUE overrides (of their curriculum or config files)
TAKE_OVERRIDES = ("chainball-identify", "chainball-curriculum", "chainball-switches", "parity")


def choices(flag: str, text: str | None, allowed) -> list[str]:
    """A comma-separated option's values, each checked against ``allowed`` (all of them when not given)."""
    values = list(allowed) if not text else [v.strip() for v in text.split(",") if v.strip()]
    for v in values:
        if v not in allowed:
            raise ConfigError(f"{flag}: got {v!r}; expected a comma-separated list of {', '.join(allowed)}")
    return values


def _ints(text: str | None, default: str, option: str, least: int = 1) -> list[int]:
    """A comma-separated option's whole numbers of at least ``least`` (``default`` when not given); anything else
    is refused in one line naming ``option``, before any work."""
    values = (text or default).split(",")
    if not all(v.strip().isdigit() and int(v) >= least for v in values):
        kind = "positive whole numbers" if least == 1 else f"whole numbers of at least {least}"
        raise ConfigError(f"{option}: got {text!r}; expected {kind} separated by commas, e.g. {default}")
    return [int(v) for v in values]


def _chainball(args) -> None:
    from . import bench
    bench.chainball_speed(_ints(args.populations, "1,16,48,256", "--populations"), steps_per_run=args.steps, out=args.out)


def _chainball_learning(args) -> None:
    from . import bench
    bench.chainball_learning(out=args.out, quick=args.quick)


def _chainball_curriculum(args) -> None:
    from . import bench
    seeds = _ints(args.table_seeds, "", "--table-seeds", least=0) if args.table_seeds else None      # none: the one study
    bench.chainball_curriculum(out=args.out, quick=args.quick, ablation=args.ablation, table_seeds=seeds,
                               overrides=args.overrides, label=args.label)


def _chainball_identify(args) -> None:
    from . import bench
    bench.chainball_identify(out=args.out, overrides=args.overrides, quick=args.quick)


def _chainball_switches(args) -> None:
    from . import bench
    bench.chainball_switches(args.out, _ints(args.table_seeds, "1,2,3,4", "--table-seeds", least=0), args.overrides)


def _parity(args) -> None:
    from . import parity
    tasks = choices("--tasks", args.tasks, parity.TASKS)
    learners = choices("--learners", args.learners, parity.LEARNERS)
    parity.parity(tasks, learners, out=args.out, overrides=args.overrides)


def _qmix(args) -> None:
    from . import bench
    bench.qmix_learning(args.env or "chainball", out=args.out, quick=args.quick)


def _football(args) -> None:
    from . import bench
    bench.football_speed(_ints(args.envs, "1024,4096", "--envs"), training=not args.no_training, out=args.out,
                         quick=args.quick, fork=args.fork, host=args.host, train_steps=args.steps or 1_000_000)


def _overcooked(args) -> None:
    from . import bench
    bench.overcooked_speed(_ints(args.envs, "1,32,1024,4096,8192", "--envs"), _ints(args.populations, "1,4,16", "--populations"),
                           steps_per_run=args.steps, training=not args.no_training, out=args.out)


def _overcooked_curriculum(args) -> None:
    from . import bench
    bench.overcooked_curriculum(out=args.out, quick=args.quick, scale=args.scale)


def _football_curriculum(args) -> None:
    from . import bench
    bench.football_curriculum(out=args.out, quick=args.quick)


#: ``medoe bench``'s benchmarks, in the order its usage lists them: name -> what runs it from the options
BENCHES: dict[str, Callable] = {
    "chainball": _chainball, "chainball-learning": _chainball_learning, "chainball-curriculum": _chainball_curriculum,
    "chainball-identify": _chainball_identify, "chainball-switches": _chainball_switches, "parity": _parity,
    "qmix": _qmix, "football": _football, "overcooked": _overcooked, "overcooked-curriculum": _overcooked_curriculum,
    "football-curriculum": _football_curriculum,
}


def check_overrides(args) -> str:
    """The benchmark ``args.which`` names (a key of ``BENCHES``), once KEY=VALUE overrides given to one that takes
    none are refused, in one line."""
    if args.overrides and args.which not in TAKE_OVERRIDES:
        raise ConfigError(f"bench {args.which}: takes no KEY=VALUE overrides (got {args.overrides[0]!r}); only "
                          f"{', '.join(TAKE_OVERRIDES[:-1])} and {TAKE_OVERRIDES[-1]} do")
    return args.which


def add_arguments(p) -> None:
    """The options of ``medoe bench`` (parser ``p``), each read by the benchmarks its help names."""
    p.add_argument("which", choices=list(BENCHES))
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="chainball-identify: overrides of identify.yaml; "
                   "chainball-curriculum: overrides of configs/chainball/curriculum.yaml (e.g. profile=reference)")
    p.add_argument("--label", default="", help="chainball-curriculum --table-seeds: name of this study's "
                   "study-LABEL.json/.md (studies in one --out folder share their stages)")
    p.add_argument("--table-seeds", default=None, help="chainball-curriculum: run the study once per table seed "
                   "(e.g. 1,2,3,4), with per-seed and pooled tables and exact returns at a common temperature")
    p.add_argument("--scale", type=int, default=30, help="overcooked-curriculum: divide the paper's budgets by this")
    p.add_argument("--env", default=None, help="qmix: the environment's configs (chainball, overcooked)")
    p.add_argument("--tasks", default=None, help="parity: mpe, overcooked (default both)")
    p.add_argument("--learners", default=None, help="parity: ippo, mappo, qmix (default all three)")
    p.add_argument("--envs", default=None, help="football: numbers of environments (default 1024,4096); "
                   "overcooked: default 1,32,1024,4096,8192")
    p.add_argument("--fork", default=None, help="football: the fork's side venv folder "
                   "(benchmarks/football_fork_venv.sh DIR), to time the paper's fork too")
    p.add_argument("--host", action="store_true", help="football: also train on the vmas backend's host loop")
    p.add_argument("--no-training", action="store_true", help="football, overcooked: environment speed only")
    p.add_argument("--ablation", action="store_true", help="chainball-curriculum: also the 8 MEDoE ablation cells")
    p.add_argument("--populations", default=None, help="chainball: population sizes (default 1,16,48,256); "
                   "overcooked: default 1,4,16")
    p.add_argument("--steps", type=int, default=None, help="chainball: env steps per run (default: by size); "
                   "overcooked: default 20480 (40 updates); football: training steps per run (default 1M)")
    p.add_argument("--quick", action="store_true", help="chainball-learning: fewer seeds and steps; "
                   "chainball-identify: two candidates, one table seed, tiny budgets; "
                   "overcooked-curriculum, football-curriculum: the preset that runs on a laptop CPU in an hour")
    p.add_argument("--out", default=None, help="where the benchmark's runs go (default: a temporary folder)")
