"""medoe render for the host envs (VMAS football, a PettingZoo env through its own renderer), MP4, refusals, and
docs/usage.md's Python example run as written. (Chainball and Overcooked frames: test_curriculum.py.)"""

from __future__ import annotations

import re
import warnings
import subprocess
from pathlib import Path

import jax
import numpy as np
import pytest

from medoe.algos import make_algo
from medoe.api import Episodes, Policy, host_seed
from medoe.core.config import ConfigError
from medoe.render import Frame, frames_of, mp4_encoder, write_gif, write_mp4
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["algo.actor.hidden=[16]", "algo.critic.hidden=[16]"]      # what is drawn does not depend on the net


def test_football_frames_show_the_simulators_positions_step_by_step():
    pytest.importorskip("vmas")
    cfg = load_config(ROOT / "configs/football/attack.yaml", ["env.max_steps=30", "env.backend=vmas", *SMALL])
    policy = Policy.untrained(cfg)
    key = jax.random.PRNGKey(4)
    played = policy.rollout(key, episodes=2)
    frames = frames_of(policy, played)
    assert len(frames) == int(played.length.sum()) and played.obs.shape[1] <= 30
    # the simulator's own trajectory: a vmas world of two copies, seeded as rollout seeds it, stepped by hand
    # with the drawn actions; positions read from its entities, not from the global state the frames use
    task = policy.env
    vec = task.make_vec(2, seed=host_seed(jax.random.split(key)[0]))
    vec.reset()
    names = [*cfg.env.agents, *cfg.env.opponents, "ball"]
    for t in range(played.obs.shape[1]):
        truth = [e.state.pos.numpy() for e in vec.scenario._dynamic]
        for f in (f for f in frames if f.step == t):
            assert sorted(f.state) == sorted(names)
            for name, pos in zip(names, truth):
                np.testing.assert_allclose(f.state[name], pos[f.episode], atol=1e-6)
        import torch
        vec.step(torch.as_tensor(np.asarray(played.action[:, t])), auto_reset=False)
    image = frames[0].image
    assert image.dtype == np.uint8 and image.shape[1] == 460         # the 2 x 1 pitch at 200 px per unit
    # the ParallelEnv draws the same picture
    from medoe.envs.football.vmas_backend import FootballParallelEnv
    env = FootballParallelEnv(task, render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape == task.render_rgb(env.state()).shape
    with pytest.raises(ConfigError, match="render_mode: got 'human'"):
        FootballParallelEnv(task, render_mode="human")


def test_a_pettingzoo_env_is_drawn_by_its_own_renderer():
    cfg = load_config(ROOT / "configs/mpe-pettingzoo/drill.yaml", SMALL)
    policy = Policy.untrained(cfg)
    key = jax.random.PRNGKey(2)
    played = policy.rollout(key, episodes=2, env_pictures=True)
    frames = frames_of(policy, played)
    assert len(frames) == int(played.length.sum()) == 50              # two 25-step episodes
    # the env's own pictures: copies made by hand, reset with rollout's seeds and stepped with the drawn actions
    from medoe.examples.mpe_spread import pettingzoo_spread
    seed = host_seed(jax.random.split(key)[0])
    for e in range(2):
        env = pettingzoo_spread(**cfg.env.kwargs, render_mode="rgb_array")
        env.reset(seed=seed + e)
        for f in (f for f in frames if f.episode == e):
            picture = env.render()
            np.testing.assert_array_equal(f.image[:picture.shape[0], :picture.shape[1]], picture)
            env.step({a: int(played.action[e, f.step, j]) for j, a in enumerate(policy.agents)})
    with pytest.raises(ConfigError, match="env_pictures=True"):
        frames_of(policy, policy.rollout(key, episodes=1))


def test_envs_that_cannot_be_drawn_are_refused_saying_what_they_must_offer(tmp_path):
    def weightless(cfg):            # (both refusals come before any action)
        return Policy(cfg, None, 1.0, False, "no weights", ())
    countdown = weightless(load_config(None, ["env={id: 'byo_envs:countdown', episode_limit: 6}",
                                              "algo.actor.kind=mlp", "algo.critic.kind=mlp"]))
    with pytest.raises(ConfigError, match=r"countdown takes no render_mode argument .*render_mode='rgb_array'"):
        countdown.rollout(jax.random.PRNGKey(0), env_pictures=True)
    matrix = weightless(load_config(None, ["env=matrix-game"]))
    with pytest.raises(ConfigError, match=r"cannot be drawn; .*render_rgb\(state\)"):
        frames_of(matrix, Episodes(*[None] * 8))          # (refused before any episode is read)


def test_mp4_has_a_frame_per_step(tmp_path, monkeypatch):
    encoder = mp4_encoder()
    if encoder is None:            # README's install (and CI's) has the video extra; a bare install may not
        pytest.skip("no MP4 encoder: pip install 'medoe[video]'")
    rng = np.random.default_rng(0)      # nine frames of an odd size (H.264 wants even sides: padded)
    frames = [Frame(rng.integers(0, 256, (37, 51, 3), dtype=np.uint8), 0, t, {}) for t in range(9)]
    jax.numpy.zeros(1).block_until_ready()          # JAX's threads running, as in medoe render
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        path = write_mp4(frames, tmp_path / "kitchen.mp4")
    assert not [w for w in seen if "os.fork" in str(w.message)]      # starting ffmpeg: no fork warning
    write_gif(frames, tmp_path / "kitchen.gif")
    assert path.read_bytes()[4:8] == b"ftyp" and not list(tmp_path.glob(".*tmp*"))
    decoded = subprocess.run([encoder, "-i", str(path), "-f", "null", "-"], capture_output=True, text=True).stderr
    assert int(re.findall(r"frame=\s*(\d+)", decoded)[-1]) == len(frames) == 9
    # an encoder that fails leaves nothing behind, and the MP4 already written stands
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", "false")        # imageio-ffmpeg's writer runs an ffmpeg that fails
    with pytest.raises(RuntimeError, match="could not write"):
        write_mp4(frames, path)
    assert path.read_bytes()[4:8] == b"ftyp" and sorted(p.name for p in tmp_path.iterdir()) == ["kitchen.gif",
                                                                                                "kitchen.mp4"]


def test_a_zoo_team_whose_weights_do_not_fit_its_config_is_refused_naming_both_shapes(tmp_path):
    """(docs/usage.md's example itself runs in tests/test_docs.py.)"""
    import medoe
    from medoe import zoo as zoo_lib
    from medoe.core.config import to_dict
    cfg = load_config(ROOT / "configs/overcooked/left.yaml", ["env.max_steps=20", *SMALL])
    policy = Policy.untrained(cfg)
    sig = zoo_lib.signature(policy.env, cfg.algo.actor, cfg.algo.critic, cfg.obs_pad_to)
    algo = make_algo(cfg.algo, policy.env)
    critic = jax.jit(algo.fresh_params)(algo.split_init_key(jax.random.PRNGKey(0)))["critic"]
    agents = {a: zoo_lib.ZooAgent(actor=jax.tree_util.tree_map(lambda x: x[i], policy.actor_params),
                                  critic=jax.tree_util.tree_map(lambda x: x[i], critic), signature=sig)
              for i, a in enumerate(policy.agents)}
    # weights from another config's networks are named with both shapes
    other = load_config(ROOT / "configs/overcooked/left.yaml", ["algo.actor.hidden=[32]", "algo.critic.hidden=[32]"])
    zoo_lib.save_team(tmp_path / "zoo", cfg.env.id, "other-0", agents,
                      {"train_config": to_dict(other), "algorithm": cfg.algo.name, "seed": 0})
    with pytest.raises(zoo_lib.ZooError, match=r"actor/layers/0/b has shape \(16,\), the role needs \(32,\)"):
        medoe.load_team(tmp_path / "zoo", "other-0")
