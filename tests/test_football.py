"""VMAS football on the vmas backend (PyPI vmas 1.5.2): spawn boxes, ball placement, drills' half restriction, rewards, observation layouts, the
batched host env (auto-reset, seeding, DLPack) and the PettingZoo adapter. Few envs: the file runs in well
under a minute on two cores."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("vmas")

from pettingzoo.test import parallel_api_test  # noqa: E402

from medoe.core.config import ConfigError  # noqa: E402
from medoe.envs import env_config, make_env  # noqa: E402
from medoe.envs.football.vmas_task import VmasFootballTask  # noqa: E402
from medoe.envs.arrays import to_jax, to_torch  # noqa: E402
from medoe.envs.football.vmas_backend import FootballParallelEnv  # noqa: E402

PRESETS = ["football", "football-attack", "football-defence"]
REACH = 0.02 + 0.025        # ball radius + agent radius


def task(env_id, **kw):
    return make_env(env_config(env_id, {"backend": "vmas", **kw}))


def world_pos(env):
    """Positions [B, n, 2] of the blue agents, the red agents, and the ball's [B, 2]."""
    sc = env.scenario
    agents = torch.stack([a.state.pos for a in [*sc.blue_agents, *sc.red_agents]], dim=1)
    return agents, sc.ball.state.pos


def assert_in_boxes(t, agents_pos, rows=None):
    for k, role in enumerate([*t.cfg.agents, *t.cfg.opponents]):
        (x0, x1), (y0, y1) = t.spawn_bounds(role)
        p = agents_pos[:, k] if rows is None else agents_pos[rows, k]
        assert torch.all((p[:, 0] >= x0 - 1e-6) & (p[:, 0] <= x1 + 1e-6)), role
        assert torch.all((p[:, 1] >= y0 - 1e-6) & (p[:, 1] <= y1 + 1e-6)), role


def test_spawn_boxes_match_the_fork_and_the_target_table():
    t = task("football")
    expect = {"LB": ((-0.7, -0.6), (0.1, 0.35)), "RB": ((-0.7, -0.6), (-0.35, -0.1)),
              "LF": ((-0.3, -0.2), (0.1, 0.25)), "RF": ((-0.3, -0.2), (-0.25, -0.1)),
              "RedLB": ((0.6, 0.7), (-0.35, -0.1)), "RedRB": ((0.6, 0.7), (0.1, 0.35)),
              "RedLF": ((0.2, 0.3), (-0.25, -0.1)), "RedRF": ((0.2, 0.3), (0.1, 0.25))}
    for role, box in expect.items():
        np.testing.assert_allclose(t.spawn_bounds(role), box, atol=1e-6)
    att, dfn = task("football-attack"), task("football-defence")
    np.testing.assert_allclose(att.spawn_bounds("LF"), ((0.2, 0.6), (0.1, 0.25)), atol=1e-6)
    np.testing.assert_allclose(att.spawn_bounds("RedLB"), ((0.6, 0.7), (-0.35, -0.1)), atol=1e-6)
    np.testing.assert_allclose(dfn.spawn_bounds("RedLF"), ((-0.6, -0.2), (-0.25, -0.1)), atol=1e-6)
    np.testing.assert_allclose(dfn.spawn_bounds("RedRF"), ((-0.6, -0.2), (0.1, 0.25)), atol=1e-6)


@pytest.mark.parametrize("env_id", PRESETS)
def test_spawns_fall_in_their_boxes_and_the_ball_at_the_right_feet(env_id):
    t = task(env_id)
    env = t.make_vec(64, seed=1)
    env.reset()
    agents, ball = world_pos(env)
    assert_in_boxes(t, agents)
    spread = agents.std(dim=0)
    assert torch.all(spread > 0.005)            # drawn, not fixed
    nb = t.n_blue
    if t.cfg.ball_at_feet == "centre":
        assert torch.all(ball == 0)
        return
    team = agents[:, :nb] if t.cfg.ball_at_feet == "blue" else agents[:, nb:]
    dist = (team - ball[:, None]).norm(dim=-1)
    assert torch.allclose(dist.min(dim=1).values, torch.full((64,), REACH), atol=1e-5)
    feet = team[torch.arange(64), dist.argmin(dim=1)]
    dx = (ball - feet)[:, 0] * (1 if t.cfg.ball_at_feet == "blue" else -1)
    assert torch.all(dx >= REACH * np.cos(np.pi / 4) - 1e-5)      # within +-45 degrees of the attacking direction
    assert len(set(dist.argmin(dim=1).tolist())) == 2              # the agent is drawn per environment


def test_auto_reset_respawns_only_finished_envs_and_keeps_the_final_observation():
    t = task("football-attack", max_steps=6)
    env = t.make_vec(16, seed=2)
    obs = env.reset()
    before = obs.clone()
    zeros = torch.zeros(16, 2, dtype=torch.int64)
    for step in range(1, 7):
        out = env.step(zeros)
        if step < 6:
            assert not out.truncated.any()
    assert torch.all(out.truncated | out.terminated) and torch.all(out.done)
    assert not torch.equal(out.final_obs, out.obs)
    assert torch.all(env.env.steps == 0)
    agents, _ = world_pos(env)
    assert_in_boxes(t, agents)
    assert not torch.equal(out.obs, before)                 # fresh draws, not the first episode again

    # one env at a time: the others are untouched
    env.reset()
    agents_before, _ = world_pos(env)
    mask = torch.zeros(16, dtype=torch.bool)
    mask[3] = True
    with env._own_rng():
        env.scenario.reset_envs(mask)
    agents_after, _ = world_pos(env)
    keep = ~mask
    assert torch.equal(agents_after[keep], agents_before[keep])
    assert not torch.equal(agents_after[3], agents_before[3])
    assert_in_boxes(t, agents_after, rows=mask)


def test_auto_reset_spawns_draw_from_the_instances_stream():
    """Two envs of one seed respawn their finished episodes alike, whatever else used torch's global RNG."""
    t = task("football-attack", max_steps=2)
    zeros = torch.zeros(4, 2, dtype=torch.int64)
    spawns = []
    for noise in (0, 5):
        env = t.make_vec(4, seed=3)
        env.reset()
        env.step(zeros)
        torch.rand(noise)
        spawns.append(env.step(zeros).obs)         # every episode ends here: the first of the next episodes
    assert torch.equal(spawns[0], spawns[1])


def _scripted_dribble(env, goal_x=1.2):
    """Each blue agent: get behind the ball (seen from the goal) and push it at the goal, with 5 actions."""
    sc = env.scenario
    ball = sc.ball.state.pos
    target = torch.tensor([goal_x, 0.0])
    d = target - ball
    d = d / d.norm(dim=-1, keepdim=True)
    acts = []
    for a in sc.blue_agents:
        behind = ball - d * REACH * 1.2
        to_behind = behind - a.state.pos
        far = to_behind.norm(dim=-1) > 0.03
        move = torch.where(far[:, None], to_behind, d)
        horizontal = move[:, 0].abs() >= move[:, 1].abs()
        act = torch.where(horizontal, torch.where(move[:, 0] > 0, 2, 1), torch.where(move[:, 1] > 0, 4, 3))
        acts.append(act)
    return torch.stack(acts, dim=1)


def test_a_scripted_attacker_scores_in_the_attack_drill_and_gets_plus_one():
    t = task("football-attack", ai_strength=0.0)      # defenders stand still: a test of the scoring path
    env = t.make_vec(12, seed=3)
    env.reset()
    scored = torch.zeros(12, dtype=torch.bool)
    for _ in range(400):
        out = env.step(_scripted_dribble(env))
        if out.done.any():
            ball_x = out.final_state[:, -4]
            goal = out.done & out.terminated & (ball_x > 1.0)
            assert torch.all(out.reward[goal] == 1.0)
            assert torch.all(out.reward[out.done & ~goal] == 0.0)
            scored |= goal
        if scored.sum() >= 3:
            break
    assert scored.sum() >= 3


@pytest.mark.parametrize("env_id,x,ends", [("football-attack", -0.05, True), ("football-attack", 0.05, False),
                                           ("football-defence", 0.05, True), ("football-defence", -0.05, False),
                                           ("football", -0.05, False), ("football", 0.05, False)])
def test_a_drill_ends_with_zero_when_the_ball_leaves_its_half(env_id, x, ends):
    t = task(env_id, ai_strength=0.0)
    env = t.make_vec(4, seed=4)
    env.reset()
    sc = env.scenario
    sc.ball.set_pos(torch.tensor([[x, 0.45]] * 4), batch_index=None)      # far from every agent
    sc.ball.set_vel(torch.zeros(4, 2), batch_index=None)
    out = env.step(torch.zeros(4, t.n_agents, dtype=torch.int64))
    assert torch.all(out.terminated == ends) and torch.all(out.done == ends)
    assert torch.all(out.reward == 0.0)


@pytest.mark.parametrize("env_id", PRESETS)
def test_rewards_are_plus_minus_one_only_on_goals(env_id):
    t = task(env_id)
    env = t.make_vec(16, seed=5)
    env.reset()
    g = torch.Generator().manual_seed(0)
    seen = set()
    for _ in range(120):
        out = env.step(torch.randint(0, 5, (16, t.n_agents), generator=g))
        ball_x = out.final_state[:, -4]
        expect = torch.where(ball_x > 1.01, 1.0, torch.where(ball_x < -1.01, -1.0, 0.0))
        assert torch.equal(out.reward, expect)
        assert torch.all(out.terminated[out.reward != 0])
        seen |= set(out.reward.tolist())
    lo, hi = t.return_bounds()
    assert all(lo <= r * t.n_agents <= hi for r in seen)
    if env_id != "football-attack":
        assert -1.0 in seen          # the AI scores against random play


def _slots(obs, k):
    """Slot k of every agent's observation (after [p, v] of self): [B, n, 4]."""
    return obs[..., 4 + 4 * k: 8 + 4 * k]


@pytest.mark.parametrize("layout", ["roles", "padded"])
def test_observation_layout_and_padding(layout):
    for env_id in PRESETS:
        t = task(env_id, obs_layout=layout)
        assert t.obs_dim == 36 and t.state_dim == 36
        env = t.make_vec(3, seed=6)
        obs = env.reset()
        env.step(torch.randint(0, 5, (3, t.n_agents)))          # non-zero velocities
        obs = env.observations()
        sc = env.scenario
        world = {**{r: a for r, a in zip(t.cfg.agents, sc.blue_agents)},
                 **{r: a for r, a in zip(t.cfg.opponents, sc.red_agents)}, "ball": sc.ball}

        def pv(e):
            return torch.cat([e.state.pos, e.state.vel], dim=-1)
        for i, ego in enumerate(t.cfg.agents):
            assert torch.allclose(obs[:, i, :4], pv(world[ego]))
            names = t.slot_names(ego)
            if layout == "roles":
                want = [r for r in t.cfg.blue_roles if r != ego] + list(t.cfg.red_roles) + ["ball"]
                assert names == [n if n in world else "-" for n in want]
            else:
                mates = [a for a in t.cfg.agents if a != ego]
                want = (mates + ["-"] * (3 - len(mates)) + list(t.cfg.opponents) + ["-"] * (4 - len(t.cfg.opponents))
                        + ["ball"])
                assert names == want
            for k, name in enumerate(names):
                got = _slots(obs, k)[:, i]
                if name == "-":
                    assert torch.all(got == 0)
                else:
                    assert torch.allclose(got, pv(world[name]) - pv(world[ego]), atol=1e-6)
        state = env.state()
        for k, role in enumerate([*t.cfg.blue_roles, *t.cfg.red_roles, "ball"]):
            got = state[:, 4 * k: 4 * k + 4]
            assert torch.all(got == 0) if role not in world else torch.allclose(got, pv(world[role]))


def test_role_slots_keep_their_meaning_between_drill_and_target_and_padded_slots_do_not():
    tgt, att, dfn = task("football"), task("football-attack"), task("football-defence")
    assert tgt.slot_names("LF") == ["LB", "RB", "RF", "RedLB", "RedRB", "RedLF", "RedRF", "ball"]
    assert att.slot_names("LF") == ["-", "-", "RF", "RedLB", "RedRB", "-", "-", "ball"]
    assert dfn.slot_names("LB") == ["RB", "-", "-", "-", "-", "RedLF", "RedRF", "ball"]
    patt = task("football-attack", obs_layout="padded")
    pdfn = task("football-defence", obs_layout="padded")
    assert patt.slot_names("LF") == ["RF", "-", "-", "RedLB", "RedRB", "-", "-", "ball"]
    assert pdfn.slot_names("LB") == ["RB", "-", "-", "RedLF", "RedRF", "-", "-", "ball"]
    assert task("football", obs_layout="padded").slot_names("LF") == tgt.slot_names("LF")
    padded = VmasFootballTask(env_config("football-attack"), obs_pad_to=40)
    env = padded.make_vec(2, seed=0)
    obs = env.reset()
    assert obs.shape == (2, 2, 40) and torch.all(obs[..., 36:] == 0)


def test_actions_move_agents_along_the_axes():
    t = task("football", ai_strength=0.0)
    for action, axis, sign in [(1, 0, -1), (2, 0, 1), (3, 1, -1), (4, 1, 1)]:
        env = t.make_vec(2, seed=7)
        env.reset()
        for _ in range(3):
            env.step(torch.full((2, 4), action, dtype=torch.int64))
        vel = torch.stack([a.state.vel for a in env.scenario.blue_agents], dim=1)
        assert torch.all(vel[..., axis] * sign > 0.01) and torch.all(vel[..., 1 - axis].abs() < 1e-4)
    env = t.make_vec(2, seed=7)
    env.reset()
    env.step(torch.zeros(2, 4, dtype=torch.int64))
    assert torch.all(torch.stack([a.state.vel for a in env.scenario.blue_agents]) == 0)


def test_seeds_are_reproducible_and_instances_do_not_share_random_streams():
    t = task("football-attack")
    acts = torch.randint(0, 5, (30, 8, 2), generator=torch.Generator().manual_seed(1))

    def run(env, other=None):
        env.reset()
        for a in acts:
            out = env.step(a)
            if other is not None:
                other.step(a)
        return out.obs

    a = run(t.make_vec(8, seed=11))
    b = run(t.make_vec(8, seed=11), other=t.make_vec(8, seed=12))    # interleaved with another instance
    c = run(t.make_vec(8, seed=13))
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_dlpack_shares_memory_on_one_device():
    x = torch.arange(12, dtype=torch.float32).reshape(3, 4)
    j = to_jax(x)
    assert j.unsafe_buffer_pointer() == x.data_ptr() and np.array_equal(np.asarray(j), x.numpy())
    back = to_torch(j, torch.device("cpu"))
    assert back.data_ptr() == x.data_ptr()


def test_config_validation_names_the_field():
    with pytest.raises(ConfigError, match="spawn: no box for 'LF'"):
        env_config("football-attack", {"spawn": {"RF": [0, 0, 0.1, 0.1]}})
    with pytest.raises(ConfigError, match="agents: got"):
        env_config("football", {"agents": ["LB", "CB"]})
    with pytest.raises(ConfigError, match="ball_at_feet: got 'LB'"):
        env_config("football-attack", {"ball_at_feet": "LB"})
    with pytest.raises(ConfigError, match="obs_layout: got 'flat'"):
        env_config("football", {"obs_layout": "flat"})


@pytest.mark.parametrize("env_id", ["football-attack", "football"])
def test_pettingzoo_parallel_api(env_id):
    env = FootballParallelEnv(env_config(env_id, {"max_steps": 25}))
    parallel_api_test(env, num_cycles=60)
    obs, _ = env.reset(seed=3)
    assert set(obs) == set(env.possible_agents) and env.state().shape == (36,)
    first = obs[env.possible_agents[0]].copy()
    obs2, _ = env.reset(seed=3)
    assert np.array_equal(first, obs2[env.possible_agents[0]])
