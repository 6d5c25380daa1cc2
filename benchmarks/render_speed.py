"""Render time per episode: play (compile included), draw, GIF, MP4, for every environment medoe draws.

    python benchmarks/render_speed.py [--seed S] [NAME=RUN_OR_TEAM ...]

Without arguments it draws untrained teams (``Policy.untrained``) of Chainball's target, Overcooked's target,
the VMAS football attack drill and 4v4 target, and the PettingZoo MPE spread drill; ``NAME=PATH`` replaces
one of them by a run folder (its run 0) or a zoo team, e.g. ``football-attack=runs/football-attack``.
Prints a Markdown table (seconds, on this machine; time it alone).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import numpy as np

from medoe.api import Policy
from medoe.render import _draws_itself, frames_of, load_target, mp4_encoder, write_gif, write_mp4
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"chainball": "configs/chainball/ippo.yaml", "overcooked": "configs/overcooked/ippo.yaml",
           "football-attack": "configs/football/attack.yaml", "football": "configs/football/ippo.yaml",
           "mpe-pettingzoo": "configs/mpe-pettingzoo/drill.yaml"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="/tmp/medoe-render-speed", help="where the GIFs and MP4s go")
    parser.add_argument("targets", nargs="*", help="NAME=RUN_OR_TEAM (NAME one of " + ", ".join(CONFIGS) + ")")
    args = parser.parse_args(argv)
    given = dict(t.split("=", 1) for t in args.targets)
    unknown = sorted(set(given) - set(CONFIGS))
    if unknown:
        parser.error(f"targets: {', '.join(unknown)}; expected names from {', '.join(CONFIGS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    encoder = mp4_encoder()
    print("| episode | frames | play (compile included) | draw | GIF | MP4 | team return |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, config in CONFIGS.items():
        policy = load_target(given[name]) if name in given else Policy.untrained(load_config(ROOT / config))
        t0 = time.perf_counter()
        played = policy.rollout(jax.random.PRNGKey(args.seed), 1, env_pictures=_draws_itself(policy))
        t1 = time.perf_counter()
        frames = frames_of(policy, played)
        t2 = time.perf_counter()
        write_gif(frames, out / f"{name}.gif")
        t3 = time.perf_counter()
        mp4 = "no encoder"
        if encoder:
            write_mp4(frames, out / f"{name}.mp4", encoder=encoder)
            mp4 = f"{time.perf_counter() - t3:.2f} s"
        what = given.get(name, "untrained")
        print(f"| {name} ({what}) | {len(frames)} | {t1 - t0:.1f} s | {t2 - t1:.2f} s | {t3 - t2:.2f} s | {mp4} | "
              f"{float(np.sum(played.returns[0])):.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
