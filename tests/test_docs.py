"""The documentation's examples, as a user runs them: every `medoe` command of README.md, docs/usage.md and
docs/reproducing.md is a valid command as written (the command line parses, its config loads with its
overrides, its budget exists); those that finish in seconds run as written; docs/usage.md's Python block runs
as written on the zoo its documented command makes. The commands that train for minutes to hours at the budget
they name are not run here (`NOT_RUN`, with the reason): their pieces run in the other tests."""

import re
import shlex
import shutil
from pathlib import Path

import pytest

from medoe.cli import build_parser, main
from medoe.cli_parse import parse, split_config

ROOT = Path(__file__).resolve().parents[1]
DOCS = ["README.md", "docs/usage.md", "docs/reproducing.md"]

#: commands whose arguments are placeholders for the reader's own files: parsed, not loaded
PLACEHOLDERS = ("<", "cfg.yaml", "runs/lr01", "ZOO/", "runs/overcooked-ippo/", "runs/chainball-ablation",
                "runs/chainball", "reproduce/chainball-paper", "runs/<")
#: commands that run as written in this file (seconds each), by their first words
#: (README's set-up main job, `medoe train configs/chainball/quickstart.yaml`, runs below with --zoo, as
#: docs/usage.md gives it; .ci/run runs README's set-up line itself)
RUN = ("medoe config show", "medoe env list", "medoe env describe", "medoe zoo ls", "medoe zoo verify")
#: why the others are not run here
NOT_RUN = "trains for minutes to hours at the budget it names (validated: parsed, config and budget loaded)"


def documented_commands() -> list[tuple[str, str]]:
    """(file, command) of every `medoe ...` line of a bash block (the bare `medoe` of `.venv/bin/medoe` too)."""
    out = []
    for doc in DOCS:
        text = (ROOT / doc).read_text()
        for block in re.findall(r"```bash\n(.*?)```", text, re.S):
            for line in block.splitlines():
                line = line.split("  #", 1)[0].strip()
                line = re.sub(r"^(\.venv/bin/)?medoe ", "medoe ", line)
                for part in line.split("&&"):
                    part = part.strip()
                    part = re.sub(r"^\.venv/bin/medoe ", "medoe ", part)
                    if part.startswith("medoe "):
                        out.append((doc, part))
    return out


def test_there_are_documented_commands_and_each_is_valid_as_written():
    from medoe.core.config import ConfigError
    from medoe.curriculum import load_curriculum
    from medoe.studies.reproduce import check_budget
    from medoe.train.config import load_config
    commands = documented_commands()
    assert len(commands) >= 40
    parser = build_parser()
    for doc, command in commands:
        argv = shlex.split(command)[1:]
        argv = [a for a in argv if not (a.startswith("[") and a.endswith("]"))]      # [--optional] in a usage line
        try:
            args = parse(parser, argv)
        except SystemExit:
            pytest.fail(f"{doc}: `{command}` does not parse")
        if any(p in command for p in PLACEHOLDERS):
            continue
        try:
            if args.func.__name__ in ("cmd_train", "cmd_config_show"):
                config, overrides = split_config(args.items)
                load_config(ROOT / config, overrides)
            elif args.func.__name__ == "cmd_curriculum_run":
                load_curriculum(ROOT / args.file, args.overrides or [])
            elif args.func.__name__ == "cmd_reproduce":
                check_budget(args.env, args.budget)
        except ConfigError as err:
            pytest.fail(f"{doc}: `{command}`: {err}")


def test_the_quick_commands_and_the_python_example_run_as_written(tmp_path, monkeypatch, capsys):
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    ran = set()
    for doc, command in documented_commands():
        if not command.startswith(RUN) or "--zoo" in command or command in ran:
            continue
        ran.add(command)
        assert main(shlex.split(command)[1:]) == 0, f"{doc}: `{command}` failed"
    assert len(ran) >= 5
    # docs/usage.md's Python example, after the command it documents to make its zoo
    text = (ROOT / "docs/usage.md").read_text()
    section = text[text.index("## From Python"):]
    make_zoo = re.search(r"```bash\n(.*?)\n```", section, re.S).group(1).strip()
    assert make_zoo == "medoe train configs/chainball/quickstart.yaml --zoo zoo"
    shutil.rmtree(tmp_path / "runs", ignore_errors=True)
    assert main(shlex.split(make_zoo)[1:]) == 0
    assert main(["zoo", "verify"]) == 0
    capsys.readouterr()
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    exec(compile(block, "docs/usage.md", "exec"), {})
    assert re.fullmatch(r"\d+ steps, team return -?\d+\.\d\d", capsys.readouterr().out.strip())
    # a second --zoo of the same names is refused before any training, naming them
    assert main(shlex.split(make_zoo)[1:]) == 2
    assert "holds team(s) quickstart-run-000" in capsys.readouterr().err
