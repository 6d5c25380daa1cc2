"""The command line before any work: the parser class that knows its own arguments (``Parser``), the parse
that lets ``KEY=VALUE`` overrides and options come in any order (``parse``), the checks of every output path
(``check_outputs``), a command's config file and overrides (``config_items``; ``medoe train``'s config and run
folder: ``train_config``), a few shared option groups, and SIGTERM as Ctrl-C. ``cli`` builds the commands on
these."""

from __future__ import annotations

import argparse
from pathlib import Path

from .core.config import ConfigError


def executor_args(p, default: str) -> None:
    p.add_argument("--executor", choices=["local", "ray"], help=f"where the tasks run (default: {default}); ray: "
                   f"pip install 'medoe[ray]' (docs/cluster.md)")
    p.add_argument("--address", help="ray: the cluster's address (default: RAY_ADDRESS, else a Ray started here)")


def out_and_progress(p, out_help: str) -> None:
    p.add_argument("--out", default=None, help=out_help)
    p.add_argument("--progress", choices=["auto", "bar", "lines", "off"], help="progress display")


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that remembers, through argparse's public calls only, what it was given: its
    arguments (``arguments``: the ``Action`` objects ``add_argument`` returned, a parent parser's included) and
    its subcommands (``subcommands``: name -> parser, under ``subcommand_dest``), so that ``parse`` can say
    what a command takes without reading argparse's internals."""

    def __init__(self, *args, parents=(), **kwargs):
        self.arguments: list[argparse.Action] = [a for p in parents for a in getattr(p, "arguments", [])]
        self.subcommands: dict[str, "Parser"] = {}
        self.subcommand_dest: str | None = None
        super().__init__(*args, parents=list(parents), **kwargs)

    def add_argument(self, *args, **kwargs):
        action = super().add_argument(*args, **kwargs)
        self.arguments.append(action)
        return action

    def add_subparsers(self, **kwargs):
        kwargs.setdefault("parser_class", Parser)
        group = super().add_subparsers(**kwargs)
        self.subcommand_dest = kwargs.get("dest")
        add, subcommands = group.add_parser, self.subcommands

        def add_parser(name, **kw):
            subcommands[name] = child = add(name, **kw)
            return child
        group.add_parser = add_parser
        return group


def group(sub, name: str, help: str, description: str, zoo_option: bool = False):
    """A command with subcommands (``medoe NAME SUBCOMMAND``): their subparsers, dest ``NAME_command``."""
    p = sub.add_parser(name, help=help, description=description)
    if zoo_option:
        p.add_argument("--zoo", default="zoo", help="zoo folder (default ./zoo)")
    subs = p.add_subparsers(dest=f"{name}_command", metavar="SUBCOMMAND", required=True)
    if zoo_option:               # --zoo before or after the subcommand (``medoe doe show TEAM --zoo DIR``):
        # each subcommand takes it too, SUPPRESS keeping one that was not given there from resetting it
        add = subs.add_parser

        def add_parser(child_name, **kw):
            child = add(child_name, **kw)
            child.add_argument("--zoo", default=argparse.SUPPRESS,       # not given here: the group's value
                               help="zoo folder (default ./zoo; also accepted before the subcommand)")
            return child
        subs.add_parser = add_parser
    return subs


def command_of(parser: Parser, args) -> tuple[Parser, str]:
    """The (sub)parser of the command ``args`` names, and that command's words (e.g. ``curriculum run``)."""
    words = []
    while True:
        name = getattr(args, parser.subcommand_dest, None) if parser.subcommand_dest else None
        if name is None:
            return parser, " ".join(words)
        words.append(name)
        parser = parser.subcommands[name]


def parse(parser: Parser, argv: list[str] | None):
    """Parse ``argv``; KEY=VALUE overrides may come before, between and after a subcommand's options
    (argparse fills a positional list once, from the first run of positionals: the rest come back unparsed and
    join it here). An unknown option, or an extra word that is not KEY=VALUE, is refused in one line."""
    args, extra = parser.parse_known_args(argv)
    if not extra:
        return args
    leaf, command = command_of(parser, args)
    options = sorted({o for a in leaf.arguments for o in a.option_strings if o.startswith("--") and o != "--help"})
    lists = [a for a in leaf.arguments if not a.option_strings and a.nargs in ("*", "+")]
    kv = next((a for a in lists if "KEY=VALUE" in str(a.metavar or "")), None)      # overrides (CONFIG first)
    plain = next((a for a in lists if a is not kv), None)                           # e.g. forgetting's RUN_DIRs
    for word in extra:
        if word.startswith("-"):
            raise ConfigError(f"{command}: unknown option {word.split('=', 1)[0]!r}; its options: "
                              f"{', '.join(options) or '(none)'}" + (", and KEY=VALUE overrides" if kv else ""))
    items = getattr(args, kv.dest) if kv else None
    for word in extra:
        if items is not None and "=" in word:
            items.append(word)
        elif items is not None and not items and str(kv.metavar).startswith("CONFIG"):
            items.append(word)                   # the config file itself, after the options
        elif plain is not None and "=" not in word:
            getattr(args, plain.dest).append(word)
        elif items is None:
            key, _, value = word.partition("=")
            hint = f" (did you mean --{key} {value}?)" if f"--{key}" in options else ""
            raise ConfigError(f"{command}: takes no KEY=VALUE overrides (got {word!r}){hint}; its options: "
                              f"{', '.join(options) or '(none)'}")
        else:
            raise ConfigError(f"{command}: unexpected argument {word!r}; expected KEY=VALUE overrides "
                              f"(e.g. seeds=4)")
    return args


def check_outputs(args) -> None:
    """Outputs checked before any work starts, each mistake in one line: --out / --out-dir naming an existing
    file (or a path inside one), or a place this user cannot write; ``medoe render``'s --out is a GIF file (a
    ``.gif`` path, not an existing folder) and its --episodes at least 1."""
    if getattr(args, "command", None) == "render":
        check_render_args(args)
        return
    for flag in ("out", "out_dir"):
        value = getattr(args, flag, None)
        if not value:
            continue
        what = f"--{flag.replace('_', '-')} {value}"
        path = Path(value)
        folder = nearest_existing(path)
        if folder is not None and not folder.is_dir():
            where = "an existing file" if folder == path else f"{folder} is a file"
            raise ConfigError(f"{what}: {where}, not a folder; expected a folder (a new one, or one medoe wrote)")
        if folder is not None:
            check_writable(folder, what)


def nearest_existing(path: Path) -> Path | None:
    """``path`` itself, or its nearest ancestor, that exists (None: none does)."""
    return next((part for part in (path, *path.parents) if part.exists()), None)


def check_writable(folder: Path, what: str) -> None:
    """Refuse, in one line, a folder this user cannot create files in (permissions, a read-only or virtual
    file system such as /proc): a file is made there and removed at once."""
    import os
    import tempfile
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".medoe-write-check-")
        os.close(fd)
        os.unlink(name)
    except OSError as err:
        raise ConfigError(f"{what}: cannot write in {folder} ({err.strerror or err}); expected a folder you can "
                          f"write") from None


def check_render_args(args) -> None:
    if args.episodes < 1:
        raise ConfigError(f"render --episodes: got {args.episodes}; expected a whole number >= 1")
    if args.out is None:
        return
    out = Path(args.out)
    if out.is_dir():
        raise ConfigError(f"render --out {args.out}: an existing folder; expected the GIF's path, e.g. "
                          f"{out / 'episode.gif'}")
    if out.suffix.lower() != ".gif":
        raise ConfigError(f"render --out {args.out}: expected a .gif path (the MP4, where written, goes beside it "
                          f"with .mp4)")
    parent = nearest_existing(out.absolute().parent)
    if parent is not None and not parent.is_dir():
        raise ConfigError(f"render --out {args.out}: {parent} is a file, not a folder")
    if parent is not None:
        check_writable(parent, f"render --out {args.out}")


def sigterm_as_ctrl_c():
    """SIGTERM (what SLURM and Kubernetes send before a kill) acts as Ctrl-C: training stops at its next
    consistent point with a checkpoint (``train.stopping.StopRequest``), elsewhere a KeyboardInterrupt unwinds (no
    half-written file or stale lock). Returns the previous handler (None: nothing installed)."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return None

    def interrupt(signum, frame):
        from .core.signals import note_stop_signal
        note_stop_signal(signum)
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, interrupt)
    return signal.SIG_DFL if previous is None else previous


def log_args(p) -> None:
    """``--wandb PROJECT``, ``--mlflow [URI]`` (the common case of ``log.trackers``) and ``--stop-grace S``
    (``log.stop_grace``): see ``log_overrides``."""
    p.add_argument("--stop-grace", metavar="SECONDS", help="after SIGTERM or Ctrl-C, checkpoint and exit within "
                   "about this many seconds (default 20; a batch scheduler's grace period)")
    p.add_argument("--wandb", metavar="PROJECT", help="also log every run to this Weights & Biases project "
                   "(offline without an API key); pip install 'medoe[wandb]'")
    p.add_argument("--mlflow", metavar="URI", nargs="?", const="", default=None,
                   help="also log every run to MLflow (URI: its tracking URI; default MLFLOW_TRACKING_URI, else "
                        "mlruns/ beside the run folders); pip install 'medoe[mlflow]'")


def log_overrides(args, items: list[str] | None = None) -> list[str]:
    """The ``log.*`` overrides that ``--stop-grace``, ``--wandb`` and ``--mlflow`` stand for (tensorboard
    kept), the grace and the trackers' packages checked now. A word that argparse took for --mlflow's URI but is a ``KEY=VALUE`` override or a config file
    (``.yaml``) goes back to ``items`` (the config file first)."""
    wandb, mlflow = getattr(args, "wandb", None), getattr(args, "mlflow", None)
    if mlflow and items is not None:
        if mlflow.endswith((".yaml", ".yml")) and (not items or "=" in items[0]):
            items.insert(0, mlflow)
            mlflow = ""
        elif "=" in mlflow and ":" not in mlflow.split("=", 1)[0]:
            items.append(mlflow)
            mlflow = ""
    grace = _stop_grace(getattr(args, "stop_grace", None))
    if wandb is None and mlflow is None:
        return grace
    names = ["tensorboard", *(["wandb"] if wandb is not None else []), *(["mlflow"] if mlflow is not None else [])]
    overrides = [f"log.trackers=[{','.join(names)}]"]
    if wandb:
        overrides.append(f"log.wandb.project={wandb}")
    if mlflow:
        overrides.append(f"log.mlflow.tracking_uri={mlflow}")
    from .train.config import LogConfig
    from .train.trackers import require_packages
    require_packages(LogConfig(trackers=names))
    return grace + overrides


def _stop_grace(text: str | None) -> list[str]:
    if text is None:
        return []
    try:
        seconds = float(text)
    except ValueError:
        seconds = float("nan")
    if not (seconds > 0 and seconds < float("inf")):
        raise ConfigError(f"--stop-grace: got {text!r}; expected a number of seconds > 0 (e.g. 20, the default)")
    return [f"log.stop_grace={seconds:g}"]


def split_config(items: list[str]) -> tuple[str | None, list[str]]:
    """(the config file, the KEY=VALUE overrides) of a command's positional words."""
    if items and "=" not in items[0]:
        return items[0], items[1:]
    return None, items


def config_items(args, missing: str) -> tuple[str, list[str]]:
    """(the config file, its overrides) of a command's ``items``, ``--stop-grace`` / ``--wandb`` / ``--mlflow``'s
    overrides after the given ones; no config file is refused with ``missing``."""
    tracking = log_overrides(args, args.items)
    config_path, overrides = split_config(args.items)
    if config_path is None:
        raise ConfigError(missing)
    return config_path, [*overrides, *tracking]


def train_config(args):
    """``medoe train``'s config, final (CONFIG with its overrides, ``--stop-grace`` / ``--wandb`` / ``--mlflow``'s
    and ``--force``'s ``memory_guard=false``), and its run folder: ``--resume RUN_DIR`` (whose config.yaml is the
    config unless CONFIG is given), else ``--out`` (default out_dir/name/<date-time>), which must not hold a run
    already. Each mistake is refused in one line before any work."""
    from .train.config import default_out_dir, load_config
    tracking = log_overrides(args, args.items)
    config_path, overrides = split_config(args.items)
    overrides = [*overrides, *tracking, *(["memory_guard=false"] if args.force else [])]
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
    return cfg, out
