"""One MEDoE and one Naive STC episode GIF of the same target team per environment."""

from __future__ import annotations

from pathlib import Path

from ...core.config import ConfigError
from ...core.records import CurriculumRecord, read_population
from ...core.style import arm_label
from ...core.paper import env_family
from ..tables import _stage_dir


def episode_gifs(records: list[tuple[Path, CurriculumRecord]], results: Path) -> tuple[list[str], float]:
    """Per environment (its first curriculum), one GIF of a final MEDoE team and one of the same target team
    under Naive STC, the evaluation's episode with seed 0 (``medoe.render``): report.md's lines and the seconds
    it took. Environments medoe cannot draw are named, not drawn."""
    import time
    from ...render import render
    t0, lines, done = time.perf_counter(), [], set()
    for path, r in records:
        ft = r.finetune
        env = env_family(ft.summary.env) if ft else ""
        if not ft or env in done:
            continue
        folder = _stage_dir(ft.dir, path)
        try:
            runs = read_population(folder).runs
        except (OSError, ValueError, KeyError, ConfigError):
            continue
        first = {}
        for i, run in enumerate(runs):
            key = (run.arm, run.team)
            first.setdefault(key, i)
        pairs = [(team, first.get(("medoe", team)), first.get(("naive", team))) for _, team in first]
        pair = next(((t, m, n) for t, m, n in pairs if m is not None and n is not None), None)
        if pair is None:            # (an ablation grid: its arms are MEDoE's variants; the next curriculum)
            continue
        done.add(env)
        team, medoe_run, naive_run = pair
        try:
            shown = []
            for arm, run in (("medoe", medoe_run), ("naive", naive_run)):
                gif, frames, _ = render(folder, run=run, episodes=1, seed=0,
                                        out=results / f"episode-{env}-{arm}.gif", mp4=False)
                shown.append(f"[{arm_label(arm)}]({gif.name}) ({len(frames)} steps)")
            lines.append(f"* {env}, target team {team}, seed 0: " + ", ".join(shown))
        except (ConfigError, OSError, RuntimeError, KeyError, ValueError) as err:   # no checkpoint, a host env, ...
            lines.append(f"* {env}: not drawn ({type(err).__name__}: {err})")
    return lines, time.perf_counter() - t0
