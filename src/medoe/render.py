"""``medoe render``: play a trained team and write an animated GIF, a frame per step.

    medoe render RUN_DIR [--run K]         a run of a population (its config.yaml and latest checkpoint)
    medoe render ZOO/TASK/TEAM             a zoo team (the folder holding its team.json)
    ... [--episodes N] [--seed S] [--greedy] [--out FILE.gif]

The episodes are those the evaluation plays with that seed (``Policy.rollout``). On every frame: the step, the
team's reward so far and each agent's action. Drawn for:

* **Chainball**: the chain of states (the own goal -1, 1..N, the goal +1) with the ball, the kick-off marker,
  and whether the joint action is the state's optimum (the forward table's best joint action);
* **Overcooked** (the split-room kitchen): counters, the chopping board, the delivery cell, the cooks with
  their facing, the tomato (fresh or chopped) and the plate, wherever they are or whoever holds them.

Any other environment is refused, saying what a renderer needs (an ``render_rgb(state)`` method). Pillow
writes the GIF; nothing needs a display.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import numpy as np

from .api import Episodes, Policy, load_run, load_team
from .core.config import ConfigError

#: Chainball's action names (two actions: pass the ball on, or hold)
_FONT_PX = 12


@dataclasses.dataclass
class Frame:
    """One drawn step: the picture and what it shows (the tests compare ``state`` with the env's)."""
    image: np.ndarray          # [H, W, 3] uint8
    episode: int
    step: int
    state: dict                # what was drawn of the env's state (Chainball: {"loc"}; Overcooked: its parts)


def _text_strip(width: int, lines: list[str]) -> np.ndarray:
    from PIL import Image, ImageDraw
    img = Image.new("RGB", (width, 6 + (_FONT_PX + 4) * len(lines)), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    for i, line in enumerate(lines):
        draw.text((6, 3 + i * (_FONT_PX + 4)), line, fill=(20, 20, 20))
    return np.asarray(img)


def _stack(top: np.ndarray, bottom: np.ndarray) -> np.ndarray:
    width = max(top.shape[1], bottom.shape[1])
    pad = lambda a: np.pad(a, ((0, 0), (0, width - a.shape[1]), (0, 0)), constant_values=255)   # noqa: E731
    return np.concatenate([pad(top), pad(bottom)], axis=0)


def _chainball_picture(env, loc: int, cell_px: int = 40) -> np.ndarray:
    from PIL import Image, ImageDraw
    n_loc = env.n_locations
    img = Image.new("RGB", (n_loc * cell_px + 8, cell_px + 26), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    terminal = set(env.cfg.terminal_states)
    for s in range(n_loc):
        x0 = 4 + s * cell_px
        fill = (235, 120, 110) if s == 0 else (120, 200, 120) if s == n_loc - 1 else \
            (200, 200, 200) if s in terminal else (240, 235, 215)
        draw.rectangle([x0, 4, x0 + cell_px - 2, 4 + cell_px - 2], fill=fill, outline=(90, 90, 90))
        label = "-1" if s == 0 else "+1" if s == n_loc - 1 else str(s)
        draw.text((x0 + 4, cell_px + 8), label, fill=(20, 20, 20))
    kick = 4 + env.cfg.spawn * cell_px + cell_px // 2
    draw.polygon([(kick - 6, cell_px + 22), (kick + 6, cell_px + 22), (kick, cell_px + 14)], fill=(40, 40, 160))
    cx = 4 + loc * cell_px + cell_px // 2 - 1
    r = cell_px // 3
    draw.ellipse([cx - r, 4 + cell_px // 2 - r - 1, cx + r, 4 + cell_px // 2 + r - 1], fill=(30, 30, 30))
    return np.asarray(img)


def is_optimal(env, loc: int, actions) -> bool:
    """Whether ``actions`` is Chainball state ``loc``'s optimal joint action (-1 entries: any action)."""
    best = env.optimal_actions[loc]
    return all(b < 0 or int(a) == int(b) for a, b in zip(actions, best))


def chainball_frames(env, episodes: Episodes, e: int) -> list[Frame]:
    frames, total = [], 0.0
    for t in range(int(episodes.length[e])):
        loc = int(episodes.state.loc[e, t])
        actions = [int(a) for a in np.asarray(episodes.action[e, t])]
        total += float(np.sum(episodes.reward[e, t]))
        at_goal = loc in (0, env.n_locations - 1)
        verdict = "kick-off step (actions ignored)" if at_goal else \
            ("the state's optimum" if is_optimal(env, loc, actions) else "not the state's optimum")
        lines = [f"episode {e}, step {t + 1}   team reward so far {total:+.1f}",
                 "actions: " + ", ".join(f"{a}={x}" for a, x in zip(env.agents, actions)) + f"   ({verdict})"]
        frames.append(Frame(_stack(_chainball_picture(env, loc), _text_strip(400, lines)), e, t, {"loc": loc}))
    return frames


def overcooked_frames(env, episodes: Episodes, e: int) -> list[Frame]:
    from .envs.overcooked import OvercookedState, unpack_state
    names = getattr(env, "action_names", None)
    frames, total = [], 0.0
    for t in range(int(episodes.length[e])):
        state = OvercookedState(*(np.asarray(x)[e, t] for x in episodes.state))
        actions = [int(a) for a in np.asarray(episodes.action[e, t])]
        total += float(np.sum(episodes.reward[e, t]))
        said = [f"{a}={names[x] if names else x}" for a, x in zip(env.agents, actions)]
        lines = [f"episode {e}, step {t + 1}   team reward so far {total:+.2f}", "actions: " + ", ".join(said)]
        picture = env.render_rgb(state)
        frames.append(Frame(_stack(picture, _text_strip(picture.shape[1], lines)), e, t, unpack_state(state)))
    return frames


def frames_of(policy: Policy, episodes: Episodes) -> list[Frame]:
    """Every step of every episode, drawn."""
    from .envs.chainball import Chainball
    from .envs.overcooked import Overcooked
    env = policy.make_env()
    if isinstance(env, Chainball):
        draw = chainball_frames
    elif isinstance(env, Overcooked):
        draw = overcooked_frames
    else:
        raise ConfigError(f"medoe render: {env.name} has no renderer here; medoe draws Chainball and its "
                          f"Overcooked kitchen (VMAS football and PettingZoo envs are not drawn yet)")
    return [f for e in range(episodes.length.shape[0]) for f in draw(env, episodes, e)]


def write_gif(frames: list[Frame], path: str | Path, ms_per_frame: int = 150) -> Path:
    """An animated GIF of the frames (written atomically)."""
    import io as _io
    from PIL import Image
    from .core.io import atomic_write
    images = [Image.fromarray(f.image) for f in frames]
    buf = _io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=ms_per_frame, loop=0)
    atomic_write(path, buf.getvalue())
    return Path(path)


def load_target(target: str | Path, run: int = 0, greedy: bool | None = None) -> Policy:
    """A run folder (``config.yaml``) or a zoo team's folder (``team.json``) as a policy."""
    path = Path(target)
    if (path / "team.json").is_file():
        return load_team(path.parent.parent, f"{path.parent.name}/{path.name}", greedy=greedy)
    if (path / "config.yaml").is_file():
        return load_run(path, run=run, greedy=greedy)
    raise ConfigError(f"medoe render: {path} is neither a run folder (config.yaml, population.json, checkpoints/) "
                      f"nor a zoo team (team.json)")


def render(target: str | Path, run: int = 0, episodes: int = 1, seed: int = 0, greedy: bool | None = None,
           out: str | Path | None = None) -> tuple[Path, list[Frame]]:
    policy = load_target(target, run, greedy)
    played = policy.rollout(jax.random.PRNGKey(seed), episodes=episodes)
    frames = frames_of(policy, played)
    out = Path(out) if out else Path(target) / f"render-run{run}-seed{seed}.gif"
    return write_gif(frames, out), frames


__all__ = ["Frame", "frames_of", "write_gif", "render", "load_target", "is_optimal"]
