"""``medoe render``: play a trained team and write an animated GIF (and an MP4 where ffmpeg is installed), a
frame per step.

    medoe render RUN_DIR [--run K]         a run of a population (its config.yaml and latest checkpoint)
    medoe render ZOO/TASK/TEAM             a zoo team (the folder holding its team.json)
    ... [--episodes N] [--seed S] [--greedy] [--out FILE.gif] [--mp4 | --no-mp4]

The episodes are those the evaluation plays with that seed (``Policy.rollout``; a host env's copies are seeded
from it, ``api.host_seed``). On every frame: the step, the
team's reward so far and each agent's action. Drawn for:

* **Chainball**: the chain of states (the own goal -1, 1..N, the goal +1) with the ball, the kick-off marker,
  and whether the joint action is the state's optimum (the forward table's best joint action);
* **Overcooked** (the split-room kitchen): counters, the chopping board, the delivery cell, the cooks with
  their facing, the tomato (fresh or chopped) and the plate, wherever they are or whoever holds them;
* **VMAS football**: the pitch, both goals, the half a drill is restricted to, both teams by role and the
  ball, from the simulator's positions (the global state; Pillow, no OpenGL);
* **your JAX env** where it offers ``render_rgb(state) -> uint8 [H, W, 3]``; **a PettingZoo env** through its
  own ``render()``, made with ``render_mode="rgb_array"`` (its factory must take that argument).

Anything else is refused, saying what it must offer. Pillow writes the GIF; nothing needs a display.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np

from .api import Episodes, Policy, load_run, load_team
from .core.config import ConfigError

_FONT_PX = 12


@dataclasses.dataclass
class Frame:
    """One drawn step: the picture and what it shows (the tests compare ``state`` with the env's)."""
    image: np.ndarray          # [H, W, 3] uint8
    episode: int
    step: int
    state: dict                # what was drawn (Chainball: {"loc"}; Overcooked: its parts; football: positions)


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


def picture_frames(env, episodes: Episodes, e: int) -> list[Frame]:
    """Frames of an env that draws its own state (``render_rgb(state)``; ``drawn_state(state)``: what the
    picture shows, for the tests): the Overcooked kitchen, the VMAS football pitch, a user's JAX env."""
    names = getattr(env, "action_names", None)
    frames, total = [], 0.0
    for t in range(int(episodes.length[e])):
        state = jax.tree_util.tree_map(lambda x: np.asarray(x)[e, t], episodes.state)
        picture = env.render_rgb(state)
        frames.append(Frame(_stack(picture, _text_strip(picture.shape[1], _step_lines(env, episodes, e, t, names))),
                            e, t, env.drawn_state(state) if hasattr(env, "drawn_state") else {}))
    return frames


def env_picture_frames(env, episodes: Episodes, e: int) -> list[Frame]:
    """Frames of a PettingZoo env drawn by its own ``render()`` (``rollout(..., env_pictures=True)``)."""
    frames = []
    for t in range(int(episodes.length[e])):
        picture = np.asarray(episodes.pictures[e, t])
        frames.append(Frame(_stack(picture, _text_strip(picture.shape[1], _step_lines(env, episodes, e, t, None))),
                            e, t, {"state": [float(x) for x in np.asarray(episodes.state[e, t])]}))
    return frames


def _step_lines(env, episodes: Episodes, e: int, t: int, names) -> list[str]:
    total = float(np.sum(np.asarray(episodes.reward)[e, :t + 1]))
    actions = [int(a) for a in np.asarray(episodes.action[e, t])]
    said = [f"{a}={names[x] if names else x}" for a, x in zip(env.agents, actions)]
    lines = [f"episode {e}, step {t + 1}   team reward so far {total:+.2f}"]
    for i in range(0, len(said), 4):                     # four agents a line
        lines.append(("actions: " if i == 0 else "         ") + ", ".join(said[i:i + 4]))
    return lines


def frames_of(policy: Policy, episodes: Episodes) -> list[Frame]:
    """Every step of every episode, drawn: Chainball by medoe's chain picture, an env with ``render_rgb(state)``
    (Overcooked, VMAS football, your own) by it, a PettingZoo env by its own ``render()`` when the episodes
    were played with ``env_pictures=True``."""
    from .envs.chainball import Chainball
    env = policy.env
    while not hasattr(env, "render_rgb") and hasattr(env, "inner"):    # wrappers (obs_pad_to's, a user's env's)
        env = env.inner
    if isinstance(env, Chainball):
        draw = chainball_frames
    elif hasattr(env, "render_rgb"):
        draw = picture_frames
    elif episodes.pictures is not None:
        draw = env_picture_frames
    elif policy.host and hasattr(env, "make_one"):
        raise ConfigError(f"medoe render: {env.name}'s episodes have no pictures; play them with "
                          f"policy.rollout(key, episodes, env_pictures=True)")
    else:
        raise ConfigError(f"medoe render: {env.name} cannot be drawn; medoe draws Chainball, the Overcooked "
                          f"kitchen and VMAS football, a JAX env that offers render_rgb(state) -> uint8 "
                          f"[H, W, 3], and a PettingZoo env whose factory takes render_mode='rgb_array' and whose "
                          f"render() then returns an RGB array")
    return [f for e in range(episodes.length.shape[0]) for f in draw(env, episodes, e)]


def _even_frames(frames: list[Frame]) -> list[np.ndarray]:
    """Every frame padded (white) to the largest frame's size, rounded up to even sides (H.264 needs them)."""
    height = max(f.image.shape[0] for f in frames)
    width = max(f.image.shape[1] for f in frames)
    height, width = height + height % 2, width + width % 2
    return [np.pad(f.image, ((0, height - f.image.shape[0]), (0, width - f.image.shape[1]), (0, 0)),
                   constant_values=255) for f in frames]


def write_gif(frames: list[Frame], path: str | Path, ms_per_frame: int = 150) -> Path:
    """An animated GIF of the frames (written atomically)."""
    import io as _io
    from PIL import Image
    from .core.io import atomic_write
    arrays = _even_frames(frames)
    # one palette for every frame, from up to 16 frames spread over the episode: 4x faster than a palette per
    # frame, and colours seen only later (a chopped tomato) are in it
    spread = np.linspace(0, len(arrays) - 1, min(16, len(arrays))).round().astype(int)
    sample = np.concatenate([arrays[i] for i in spread], axis=0)
    palette = Image.fromarray(sample).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(x).quantize(palette=palette, dither=Image.Dither.NONE) for x in arrays]
    buf = _io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=ms_per_frame, loop=0)
    atomic_write(path, buf.getvalue())
    return Path(path)


def mp4_encoder() -> str | None:
    """The ffmpeg that imageio-ffmpeg (the ``video`` extra) writes MP4 with: its bundled build, or an ffmpeg on
    PATH, or ``IMAGEIO_FFMPEG_EXE``; None without imageio-ffmpeg or any ffmpeg."""
    try:
        import imageio_ffmpeg
        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return None


def write_mp4(frames: list[Frame], path: str | Path, ms_per_frame: int = 150) -> Path:
    """An H.264 MP4 of the frames through imageio-ffmpeg's writer, written atomically
    (``core.io.atomic_output``); a ConfigError without an encoder, a RuntimeError with ffmpeg's message if it
    fails (the MP4 already at ``path``, if any, stands)."""
    from .core.io import atomic_output
    if mp4_encoder() is None:
        raise ConfigError("mp4: no encoder; install medoe's video extra (pip install 'medoe[video]': imageio-ffmpeg) "
                          "or write the GIF only (--no-mp4)")
    import imageio_ffmpeg
    images = _even_frames(frames)
    height, width = images[0].shape[:2]
    with atomic_output(path) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (width, height), fps=1000 / ms_per_frame, codec="libx264", quality=None,
            macro_block_size=1, ffmpeg_log_level="error", output_params=["-movflags", "+faststart", "-f", "mp4"])
        try:
            with warnings.catch_warnings():
                # starting ffmpeg forks this (JAX-threaded) process; the child only execs ffmpeg, touching no lock
                # or JAX state, so the deadlock JAX's os.fork warning is about cannot happen here
                warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
                writer.send(None)              # start ffmpeg
            for image in images:
                writer.send(np.ascontiguousarray(image))
            writer.close()
        except (OSError, RuntimeError, StopIteration) as error:
            raise RuntimeError(f"ffmpeg ({mp4_encoder()}) could not write {path}: {error}") from None
        with open(tmp, "rb") as f:             # an ffmpeg that died after taking every frame (a full pipe
            if f.read(8)[4:8] != b"ftyp":      # buffer hides it) leaves no MP4
                raise RuntimeError(f"ffmpeg ({mp4_encoder()}) could not write {path}: it wrote no MP4")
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


class Rendered(NamedTuple):
    gif: Path
    frames: list[Frame]
    mp4: Path | None          # None: not asked for, or no encoder (auto), or the encoder failed (auto; a warning)


def render(target: str | Path, run: int = 0, episodes: int = 1, seed: int = 0, greedy: bool | None = None,
           out: str | Path | None = None, mp4: bool | None = None) -> Rendered:
    """Play ``episodes`` episodes of ``target`` with key ``seed`` and write the GIF ``out`` (default: a run
    folder's ``TARGET/render-runK-seedS.gif``; for a zoo team ``render-TASK-TEAM-seedS.gif`` in the working
    directory, so that the zoo holds only what the zoo wrote); ``mp4``: also an MP4 beside it (True: or fail;
    None: where an encoder is installed, warning if it fails; False: no)."""
    policy = load_target(target, run, greedy)
    played = policy.rollout(jax.random.PRNGKey(seed), episodes=episodes, env_pictures=_draws_itself(policy))
    frames = frames_of(policy, played)
    if out is None:
        team = Path(target)
        out = (Path(f"render-{team.parent.name}-{team.name}-seed{seed}.gif") if (team / "team.json").is_file()
               else team / f"render-run{run}-seed{seed}.gif")
    out = Path(out)
    gif, video = write_gif(frames, out), None
    encoder = mp4_encoder() if mp4 is not False else None
    if mp4 or (mp4 is None and encoder is not None):
        try:
            video = write_mp4(frames, gif.with_suffix(".mp4"))
        except RuntimeError as err:
            if mp4:
                raise
            warnings.warn(f"medoe render: no MP4 ({err}); the GIF is written", stacklevel=2)
    return Rendered(gif, frames, video)


def _draws_itself(policy: Policy) -> bool:
    """A PettingZoo env, drawn by its own render()."""
    return policy.host and hasattr(policy.env, "make_one")


__all__ = ["Frame", "Rendered", "frames_of", "write_gif", "write_mp4", "mp4_encoder", "render", "load_target",
           "is_optimal"]
