"""Where a 4v4 football step spends its time (issue 55): the raw loop of `medoe bench football --no-training`
(the AI playing, random blue actions, auto-reset, the observations built) compiled once, profiled by JAX's
profiler, and every compiled kernel's time given to the part of the step it belongs to. The parts are the named
scopes of `envs/football` (`ai`, `off_ball`, `shoot_or_pass`, `shot_lanes`, `pass_values`, `go_to`,
`physics`, `observations`, `reset`): a kernel belongs to the innermost scope of its root instruction; `ai`
alone is what `FootballAI.act` computes itself (possession, the beams from the ball and from each red agent,
the pass choice), and "step" what is outside every scope (the random draws, layout moves, rewards).

    .venv/bin/python benchmarks/football_profile.py [--envs 1024,4096] [--steps 20]

Kernels run on XLA's two CPU threads at once, so the per-step milliseconds are CPU time, and add up to more
than the step's wall time. The profiler's own cost is in every number alike.
"""

import argparse
import collections
import glob
import re
import tempfile

import jax

from medoe.envs import env_config, make_env
from medoe.studies.rates import random_loop

SCOPES = ("off_ball", "shoot_or_pass", "shot_lanes", "pass_values", "go_to", "ai", "physics", "observations",
          "reset")
INSTRUCTION = re.compile(r'^\s+(?:ROOT )?%([\w.\-]+) = .*?op_name="([^"]*)"', re.M)


def part_of(op_name: str) -> str:
    segments = op_name.split("/")
    for segment in reversed(segments):
        if segment in SCOPES:
            return segment
    return "step"


def profile(env, n_envs: int, n_steps: int) -> tuple[dict, float]:
    compiled = jax.jit(random_loop(env, n_envs, n_steps, with_obs=True)).lower(jax.random.PRNGKey(0)).compile()
    parts = {name: part_of(op) for name, op in INSTRUCTION.findall(compiled.as_text())}
    jax.block_until_ready(compiled(jax.random.PRNGKey(0)))
    with tempfile.TemporaryDirectory() as trace:
        with jax.profiler.trace(trace):
            jax.block_until_ready(compiled(jax.random.PRNGKey(1)))
        from jax._src.profiler import ProfileData
        data = ProfileData.from_file(glob.glob(f"{trace}/**/*.xplane.pb", recursive=True)[0])
    per_part, wall = collections.Counter(), 0.0
    for plane in data.planes:
        for line in plane.lines:
            for event in line.events:
                if event.name in parts:
                    per_part[parts[event.name]] += event.duration_ns / 1e6 / n_steps
                elif event.name.startswith("ThunkExecutor::Execute (wait"):
                    wall = max(wall, event.duration_ns / 1e6 / n_steps)
    return per_part, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", default="1024,4096")
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    env = make_env(env_config("football"))
    sizes = [int(e) for e in args.envs.split(",")]
    results = {n: profile(env, n, args.steps) for n in sizes}
    print("part of the step".ljust(16) + "".join(f"{f'{n} envs: ms':>16}{'share':>7}" for n in sizes))
    order = sorted(SCOPES + ("step",), key=lambda p: -results[sizes[-1]][0][p])
    for part in order:
        cells = [(results[n][0][part], results[n][0][part] / sum(results[n][0].values())) for n in sizes]
        print(part.ljust(16) + "".join(f"{ms:16.2f}{share:7.0%}" for ms, share in cells))
    print("kernels, CPU".ljust(16) + "".join(f"{sum(results[n][0].values()):16.2f}{'':7}" for n in sizes))
    print("step, wall".ljust(16) + "".join(f"{results[n][1]:16.2f}{'':7}" for n in sizes))


if __name__ == "__main__":
    main()
