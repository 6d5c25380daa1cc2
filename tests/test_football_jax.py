"""VMAS football on the jax backend (the paper's fork in JAX): the port against the fork's own numbers (the
fixture ``benchmarks/football_fidelity.py`` wrote), resets, rewards and episode ends, observation layouts,
the backend's config checks, and training without torch."""

import json
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from medoe.core.config import ConfigError
from medoe.envs import env_config, make_env
from medoe.envs.football import ai, physics
from medoe.envs.football.ai import AIState, LIDAR, torch_linspace
from medoe.envs.football.env import FootballEnv

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "data" / "football_fork.npz"
TASKS = {"target": "football", "attack": "football-attack", "defence": "football-defence"}
AI_KEYS = ("shooting", "preshoot", "target_pos", "target_vel", "start_pos", "start_vel", "timer")
REACH = 0.02 + 0.025


def env_of(env_id, **kw):
    return make_env(env_config(env_id, kw))


_STEPS = {}


def stepper(env_id):
    """``env_id``'s environment and its jit-compiled ``step_env``, compiled once for the module."""
    if env_id not in _STEPS:
        env = env_of(env_id)
        _STEPS[env_id] = env, jax.jit(env.step_env)
    return _STEPS[env_id]


def fixture_groups():
    with np.load(FIXTURE) as z:
        data = {k: z[k] for k in z.files}
    parts = {}
    for key, value in data.items():              # task/source/name: the synthetic and played states of a task
        task, source, name = key.split("/", 2)
        parts.setdefault(task, {}).setdefault(name, []).append(value)
    return {task: {name: np.concatenate(values) for name, values in named.items()} for task, named in parts.items()}


@pytest.fixture(scope="module")
def fork_cases():
    return fixture_groups()


def test_one_step_of_physics_matches_the_fork(fork_cases):
    worst = 0.0
    for task, case in fork_cases.items():
        env = env_of(TASKS[task])
        skip = physics.vmas_line_skip(env.pitch, case["pos"])       # the fork's batch-wide skip, for these states
        ball_u = jax.jit(env.ball_impulse)(case["pos"], case["vel"])
        np.testing.assert_allclose(ball_u, case["fork_ball_u"], atol=1e-7)
        force = np.concatenate([env.blue_force[case["blue_action"]], case["fork_red_u"], np.asarray(ball_u)[:, None]],
                               axis=1)
        pos, vel = jax.jit(lambda p, v, f: env.physics_step(p, v, f, skip))(case["pos"], case["vel"], force)
        worst = max(worst, float(np.abs(pos - case["fork_next_pos"]).max()),
                    float(np.abs(vel - case["fork_next_vel"]).max()))
    assert worst <= 1e-5


def test_the_ai_chooses_the_forks_forces_and_memory(fork_cases):
    same, total = 0, 0
    for task, case in fork_cases.items():
        env = env_of(TASKS[task])
        memory = AIState(*[jnp.asarray(case[k]) for k in AI_KEYS])
        force, after = jax.jit(env.ai_act)(case["pos"], case["vel"], memory, case["noise"])
        agree = np.abs(np.asarray(force) - case["fork_red_u"]).max(axis=(1, 2)) <= 1e-5
        agree &= np.all(np.asarray(after.shooting) == case["fork_next_shooting"], axis=1)
        agree &= np.all(np.asarray(after.preshoot) == case["fork_next_preshoot"], axis=1)
        agree &= np.all(np.asarray(after.timer) == case["fork_next_timer"], axis=1)
        same, total = same + int(agree.sum()), total + len(agree)
    assert total >= 500 and same >= 0.99 * total            # a decision exactly at a threshold may go either way


def test_the_beams_and_roles_are_torchs_linspace_bit_for_bit():
    assert LIDAR.dtype == np.float32 and LIDAR.shape == (128,)
    assert LIDAR[0] == np.float32(-np.pi) and np.all(np.diff(LIDAR) > 0)
    assert torch_linspace(0.5, 1.0, 4).tolist() == [0.5, np.float32(2 / 3), np.float32(5 / 6), 1.0]
    torch = pytest.importorskip("torch")
    expect = torch.linspace(-torch.pi, torch.pi - 2 * torch.pi / 128, 128).numpy()
    assert np.array_equal(LIDAR, expect)


def test_the_beams_below_an_angle_are_counted_as_comparing_all_128():
    around = [np.float32(a) + np.float32(k) * np.spacing(np.float32(a)) for a in LIDAR for k in range(-5, 6)]
    angles = np.concatenate([np.array(around, np.float32), np.float32([np.pi, -np.pi, 4.0, -4.0, np.nan]),
                             np.random.default_rng(0).uniform(-3.2, 3.2, 20_000).astype(np.float32)])
    for strict in (True, False):
        below = LIDAR[None] < angles[:, None] if strict else LIDAR[None] <= angles[:, None]
        counted = jax.jit(lambda a: ai._count_below(a, strict))(angles)
        np.testing.assert_array_equal(counted, below.sum(axis=1))


@pytest.mark.parametrize("env_id", list(TASKS.values()))
def test_resets_draw_spawn_boxes_and_place_the_ball(env_id):
    env = env_of(env_id)
    obs, state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 256))
    pos = np.asarray(state.pos)
    for k, role in enumerate([*env.cfg.agents, *env.cfg.opponents]):
        (x0, x1), (y0, y1) = env.spawn_bounds(role)
        assert np.all((pos[:, k, 0] >= x0 - 1e-6) & (pos[:, k, 0] <= x1 + 1e-6)), role
        assert np.all((pos[:, k, 1] >= y0 - 1e-6) & (pos[:, k, 1] <= y1 + 1e-6)), role
    assert np.all(np.asarray(state.vel) == 0) and not np.any(np.asarray(state.ai.shooting))
    ball = pos[:, -1]
    if env.cfg.ball_at_feet == "centre":
        assert np.all(ball == 0)
    else:
        nb = env.n_blue
        team = pos[:, :nb] if env.cfg.ball_at_feet == "blue" else pos[:, nb:-1]
        dist = np.linalg.norm(team - ball[:, None], axis=-1)
        np.testing.assert_allclose(dist.min(axis=1), REACH, atol=1e-5)
        attacking = 1 if env.cfg.ball_at_feet == "blue" else -1
        feet = team[np.arange(256), dist.argmin(axis=1)]
        assert np.all((ball - feet)[:, 0] * attacking >= REACH * np.cos(np.pi / 4) - 1e-5)
        assert len(set(dist.argmin(axis=1).tolist())) == 2              # the agent is drawn per environment
    assert obs.shape == (256, env.n_agents, 36)


def place(env, ball, ball_vel=(0.0, 0.0)):
    """A fresh state of ``env`` with the ball at ``ball`` (moving at ``ball_vel``)."""
    _, state = env.reset(jax.random.PRNGKey(1))
    pos = state.pos.at[-1].set(jnp.asarray(ball, jnp.float32))
    return state._replace(pos=pos, vel=state.vel.at[-1].set(jnp.asarray(ball_vel, jnp.float32)))


ENDS = {   # ball position, velocity -> blue's reward, terminated
    "football": [((1.02, 0.0), (0.0, 0.0), 1.0, True),                 # past the goal line: blue scores
                 ((-1.02, 0.05), (0.0, 0.0), -1.0, True),              # red scores
                 ((0.5, 0.2), (0.0, 0.0), 0.0, False)],
    "football-attack": [((0.003, 0.1), (-0.3, 0.0), 0.0, True),        # into blue's half: out of play, 0
                        ((0.5, 0.1), (0.0, 0.0), 0.0, False)],
    "football-defence": [((-0.003, 0.1), (0.3, 0.0), 0.0, True),       # cleared past halfway: 0
                         ((-0.5, 0.1), (0.0, 0.0), 0.0, False)]}


@pytest.mark.parametrize("env_id", list(ENDS))
def test_goals_score_plus_minus_one_and_drills_end_when_the_ball_leaves_their_half(env_id):
    env, step = stepper(env_id)
    for ball, vel, reward, done in ENDS[env_id]:
        _, state, r, terminated, truncated = step(jax.random.PRNGKey(2), place(env, ball, vel),
                                                  jnp.zeros(env.n_agents, jnp.int32))
        assert bool(terminated) == done and not bool(truncated), (ball, vel)
        assert np.all(np.asarray(r) == reward), (ball, vel)


def test_the_walls_keep_the_ball_out_of_the_goal_but_in_the_mouth_and_episodes_end_at_max_steps():
    env, step = stepper("football")
    state = place(env, (0.97, 0.3), (0.3, 0.0))        # beside the goal, at the wall: bounces, no goal
    for _ in range(6):
        _, state, r, term, trunc = step(jax.random.PRNGKey(3), state, jnp.zeros(4, jnp.int32))
        assert not bool(term) and not bool(trunc)
    assert float(state.pos[-1, 0]) < 1.0
    assert env.max_steps == 1024                       # the paper's limit (the fork cuts after 1,025)
    _, state, _, term, trunc = step(jax.random.PRNGKey(5), state._replace(t=jnp.int32(1022)), jnp.zeros(4, jnp.int32))
    assert not bool(trunc)
    _, state, _, term, trunc = step(jax.random.PRNGKey(5), state, jnp.zeros(4, jnp.int32))
    assert bool(trunc) and not bool(term) and int(state.t) == 1024


@pytest.mark.parametrize("layout", ["roles", "padded"])
def test_observation_layouts_and_global_state(layout):
    env = env_of("football-attack", obs_layout=layout)
    obs, state = env.reset(jax.random.PRNGKey(6))
    pos = np.asarray(state.pos)
    lf = np.asarray(obs)[0]                                      # LF: [p, v] then 8 slots of [dp, dv]
    np.testing.assert_allclose(lf[:2], pos[0])
    slots = lf[4:].reshape(-1, 4)
    if layout == "roles":       # LB, RB, RF, RedLB, RedRB, RedLF, RedRF, ball
        present = {2: 1, 3: 2, 4: 3, 7: 4}
    else:                       # RF, -, -, RedLB, RedRB, -, -, ball
        present = {0: 1, 3: 2, 4: 3, 7: 4}
    for slot in range(8):
        if slot in present:
            np.testing.assert_allclose(slots[slot, :2], pos[present[slot]] - pos[0], atol=1e-6)
        else:
            assert np.all(slots[slot] == 0)
    gs = np.asarray(env.global_state(state)).reshape(-1, 4)     # LB RB LF RF RedLB RedRB RedLF RedRF ball
    np.testing.assert_allclose(gs[[2, 3, 4, 5, 8], :2], pos)
    assert np.all(gs[[0, 1, 6, 7]] == 0)
    assert env.render_rgb(env.global_state(state)).shape[1] == 460
    assert env.render_rgb(state).shape == env.render_rgb(env.global_state(state)).shape     # medoe render's way
    drawn = env.drawn_state(state)
    np.testing.assert_allclose(drawn["ball"], pos[-1], atol=1e-6)
    np.testing.assert_allclose(drawn["RedLB"], pos[2], atol=1e-6)


def test_backend_choices_and_the_keys_each_backend_reads(monkeypatch):
    assert isinstance(env_of("football-attack"), FootballEnv)
    with pytest.raises(ConfigError, match=r"env.backend: got 'torch'; expected one of 'jax', 'vmas'"):
        env_config("football", {"backend": "torch"})
    with pytest.raises(ConfigError, match=r"env.torch_threads: got 2; only the vmas backend reads it"):
        env_config("football", {"torch_threads": 2})
    with pytest.raises(ConfigError, match=r"ai_dribble_speed: got 0.5; only the jax backend reads it"):
        env_config("football", {"backend": "vmas", "ai_dribble_speed": 0.5})
    import importlib.util
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in ("torch", "vmas") else
                        real(name, *a))
    with pytest.raises(ConfigError, match=r"pip install 'medoe\[vmas\]'"):
        env_config("football", {"backend": "vmas"})


def test_the_ais_settings_reach_it():
    slow = env_of("football", ai_dribble_speed=0.2, ai_start_vel_mag=0.5, ai_behind_frac=0.1)
    assert (slow.ai.p.dribble_speed, slow.ai.p.start_vel_mag, slow.ai.p.behind_frac) == (0.2, 0.5, 0.1)
    assert env_of("football").ai.p.dribble_speed == 0.75


_TINY_TRAIN = ("'seeds=1', 'total_steps=256', 'algo.n_envs=8', 'algo.n_steps=16', 'algo.actor.hidden=[8]', "
               "'algo.critic.hidden=[8]', 'algo.n_epochs=1', 'eval.period=256', 'eval.episodes=2', "
               "'env.max_steps=32', 'log.progress=off'")


def _without_torch(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code + "; print('TORCH' if 'torch' in sys.modules else 'NO-TORCH')"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout.strip().splitlines()[-1]


def test_the_football_training_path_never_imports_torch():
    """The default suite's guard (the whole run below is slow: football compiles for a minute): the CLI, the
    config, the stepper medoe train picks, the environment and one traced update of the algorithm."""
    code = ("import sys, jax; import medoe.cli; from medoe.train.config import load_config; "
            "from medoe.train.trainers import stepper_for; from medoe.envs.build import build_env; "
            "from medoe.algos import make_algo; "
            f"cfg = load_config('{ROOT / 'configs/football/attack.yaml'}', [{_TINY_TRAIN}]); "
            "assert stepper_for(cfg).__name__ == 'CompiledStepper'; env = build_env(cfg); "
            "algo = make_algo(cfg.algo, env, None, cfg.total_steps); "
            "jax.eval_shape(lambda k: algo.train_step(algo.init(k), algo.default_hyper()), jax.random.PRNGKey(0))")
    assert _without_torch(code) == "NO-TORCH"


@pytest.mark.slow
def test_medoe_train_on_football_never_imports_torch(tmp_path):
    code = ("import sys; from medoe.cli import main; "
            f"rc = main(['train', '{ROOT / 'configs/football/attack.yaml'}', {_TINY_TRAIN}, "
            f"'--out', '{tmp_path / 'run'}']); assert rc == 0")
    assert _without_torch(code) == "NO-TORCH"
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["env"] == "football-attack"
