"""Chainball: table generation, exact DP values, transition statistics, rewards, dead step, terminations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from medoe.core.config import ConfigError
from medoe.envs import env_config, make_env
from medoe.envs.chainball import back_probabilities, chainball_dp, chainball_tables
from medoe.envs.pettingzoo import PettingZooEnv


def target(**kw):
    return env_config("chainball-11", kw)


def test_target_table_has_one_optimal_joint_action_per_state_and_uniform_noise():
    cfg = target(simplification="none")
    table, optimal = chainball_tables(cfg)
    assert table.shape == (13, 4, 4, 4, 4)
    for s in range(1, 12):
        flat = table[s].reshape(-1)
        assert np.sum(flat == 0.8) == 1
        assert table[(s, *optimal[s])] == 0.8
        noise = flat[flat != 0.8]
        assert noise.min() >= 0.0 and noise.max() <= 0.5
    noise = table[1:12].reshape(-1)
    noise = noise[noise != 0.8]
    assert abs(noise.mean() - 0.25) < 0.01 and abs(noise.var() - 0.25 ** 2 / 3) < 0.002   # U(0, 0.5)


def test_tables_follow_the_seed():
    a, _ = chainball_tables(target(table_seed=3))
    b, _ = chainball_tables(target(table_seed=3))
    c, _ = chainball_tables(target(table_seed=4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_simplified_states_paper_and_reference_readings():
    paper, opt = chainball_tables(target(simplification="paper"))
    ref, opt_r = chainball_tables(target(simplification="reference"))
    np.testing.assert_array_equal(opt, opt_r)
    assert list(opt[5][[1, 3]]) == [-1, -1] and list(opt[7][[0, 2]]) == [-1, -1]
    # paper: F5 depends only on (a1, a3), F7 only on (a2, a4) -- the whole table
    assert np.allclose(paper[5], paper[5][:, :1, :, :1])
    assert np.allclose(paper[7], paper[7][:1, :, :1, :])
    # reference: only the optimal entries are wildcarded; the rest depends on all four actions
    assert not np.allclose(ref[5], ref[5][:, :1, :, :1])
    assert np.all(ref[5][opt[5][0], :, opt[5][2], :] == 0.8)
    assert np.sum(ref[5] == 0.8) == 16 and np.sum(paper[5] == 0.8) == 16
    # other states are untouched by the simplification
    np.testing.assert_array_equal(paper[3], ref[3])


def test_source_optimal_actions_overlap_with_the_target_and_differ_elsewhere():
    _, x = chainball_tables(target())
    _, att = chainball_tables(env_config("chainball-11-att-differ"))
    _, dfn = chainball_tables(env_config("chainball-11-def-differ"))
    for s in (1, 2, 3, 4):
        assert list(dfn[s]) == list(x[s][[0, 1]])
    for s in (8, 9, 10, 11):
        assert list(att[s]) == list(x[s][[2, 3]])
    for s in (5, 6):        # Def's other live states
        for k, role in enumerate((0, 1)):
            if x[s][role] >= 0:
                assert dfn[s][k] != x[s][role]
    for s in (6, 7):        # Att's other live states
        for k, role in enumerate((2, 3)):
            if x[s][role] >= 0:
                assert att[s][k] != x[s][role]
    # the identified default shares the target's optimum on every live state
    _, att_default = chainball_tables(env_config("chainball-11-att"))
    _, def_default = chainball_tables(env_config("chainball-11-def"))
    assert all(att_default[s][k] == x[s][r] for s in range(6, 12) for k, r in enumerate((2, 3)) if x[s][r] >= 0)
    assert all(def_default[s][k] == x[s][r] for s in range(1, 7) for k, r in enumerate((0, 1)) if x[s][r] >= 0)
    # a different table seed moves the target and its sources together
    _, x2 = chainball_tables(target(table_seed=9))
    _, att2 = chainball_tables(env_config("chainball-11-att", {"table_seed": 9}))
    assert all(list(att2[s]) == list(x2[s][[2, 3]]) for s in (8, 9, 10, 11))


@pytest.mark.parametrize("seed", [1, 2, 7, 123])
@pytest.mark.parametrize("simplification", ["paper", "reference", "none"])
def test_dp_target_optimum_is_16_41_whatever_the_noise(seed, simplification):
    dp = chainball_dp(target(table_seed=seed, simplification=simplification))
    assert dp.best_team == pytest.approx(16.41, abs=0.01)
    assert dp.best == pytest.approx(dp.best_team / 4)
    assert -86.5 < dp.worst_team < -81.5


def test_dp_source_optima_match_the_reconstruction():
    assert chainball_dp(env_config("chainball-11-att")).best_team == pytest.approx(1.54, abs=0.005)
    assert chainball_dp(env_config("chainball-11-def-differ")).best_team == pytest.approx(-0.44, abs=0.005)  # spawn 3
    assert chainball_dp(env_config("chainball-11-def")).best_team == pytest.approx(-0.31, abs=0.005)         # spawn 4


def test_dp_worst_case_with_near_zero_forward_probability_matches_spec():
    cfg = target()
    table, _ = chainball_tables(cfg)
    table[1:12] = 0.002
    table[1:12].reshape(11, -1)[:, 0] = 0.8
    assert chainball_dp(cfg, table).worst_team == pytest.approx(-84.3, abs=0.1)


def _rollout_optimal(env, n_envs, key):
    """Monte-Carlo return of always playing the optimal joint action (wildcards -> action 0)."""
    opt = jnp.asarray(np.maximum(env.optimal_actions, 0), jnp.int32)

    def episode(k):
        k0, k1 = jax.random.split(k)
        obs, state = env.reset(k0)

        def step(carry, kk):
            state, alive, ret = carry
            _, state2, r, term, trunc = env.step_env(kk, state, opt[state.loc])
            return (state2, alive & ~(term | trunc), ret + r[0] * alive), None
        (_, _, ret), _ = jax.lax.scan(step, (state, True, 0.0), jax.random.split(k1, env.max_steps))
        return ret
    return jax.jit(jax.vmap(episode))(jax.random.split(key, n_envs))


@pytest.mark.parametrize("env_id", ["chainball-11", "chainball-11-att", "chainball-11-def"])
def test_monte_carlo_return_of_the_optimal_policy_matches_dp(env_id):
    env = make_env(env_config(env_id))
    returns = np.asarray(_rollout_optimal(env, 20000, jax.random.PRNGKey(0)))
    sem = returns.std() / np.sqrt(len(returns))
    assert abs(returns.mean() - env.dp.best) < 4 * sem + 1e-3


def test_transition_statistics_match_the_table():
    env = make_env(target())
    s, action = 4, jnp.array([1, 3, 0, 2], jnp.int32)
    state = env.reset(jax.random.PRNGKey(0))[1]._replace(loc=jnp.int32(s))
    n = 200_000
    keys = jax.random.split(jax.random.PRNGKey(1), n)
    _, nxt, r, term, trunc = jax.jit(jax.vmap(lambda k: env.step_env(k, state, action)))(keys)
    locs = np.asarray(nxt.loc)
    f = env.table[(s, 1, 3, 0, 2)]
    p_fwd = np.mean(locs == s + 1)
    assert abs(p_fwd - f) < 4 * np.sqrt(f * (1 - f) / n)
    back = np.bincount(locs[locs < s], minlength=s) / np.sum(locs < s)
    expected = back_probabilities(11, 1.5)[s, :s]
    np.testing.assert_allclose(back, expected, atol=0.01)
    np.testing.assert_allclose(expected, 1.5 ** np.arange(s) / np.sum(1.5 ** np.arange(s)))
    # conceding from state 4 is possible (location 0 is part of the backward support) and pays -1
    conceded = locs == 0
    assert conceded.any()
    assert np.all(np.asarray(r)[conceded] == -1.0) and np.all(np.asarray(r)[~conceded] == 0.0)
    assert not np.asarray(term).any() and not np.asarray(trunc).any()


def test_scoring_pays_one_then_a_dead_kick_off_step():
    cfg = target(optimal_prob=1.0)
    env = make_env(cfg)
    opt = jnp.asarray(np.maximum(env.optimal_actions[11], 0), jnp.int32)
    _, state = env.reset(jax.random.PRNGKey(0))
    state = state._replace(loc=jnp.int32(11))
    obs, state, r, term, trunc = env.step_env(jax.random.PRNGKey(1), state, opt)
    assert int(state.loc) == 12 and float(r[0]) == 1.0 and np.all(np.asarray(r) == 1.0)
    assert np.argmax(np.asarray(obs[0])) == 12 and not bool(term)
    for a in ([0, 0, 0, 0], [3, 3, 3, 3]):   # the dead step ignores the actions and restarts at the spawn
        obs2, state2, r2, _, _ = env.step_env(jax.random.PRNGKey(2), state, jnp.array(a, jnp.int32))
        assert int(state2.loc) == 6 and float(r2[0]) == 0.0


def test_target_runs_exactly_90_steps_and_sources_end_on_goals_and_terminal_states():
    env = make_env(target())
    _, state = env.reset(jax.random.PRNGKey(0))
    step = jax.jit(env.step_env)
    for t in range(90):
        _, state, _, term, trunc = step(jax.random.PRNGKey(t), state, jnp.zeros(4, jnp.int32))
        assert not bool(term)
        assert bool(trunc) == (t == 89)
    att = make_env(env_config("chainball-11-att", {"optimal_prob": 1.0}))
    _, st = att.reset(jax.random.PRNGKey(0))
    assert int(st.loc) == 9
    opt = lambda loc: jnp.asarray(np.maximum(att.optimal_actions[loc], 0), jnp.int32)
    _, st, r, term, _ = att.step_env(jax.random.PRNGKey(0), st, opt(9))
    _, st, r, term, _ = att.step_env(jax.random.PRNGKey(0), st, opt(10))
    _, st, r, term, _ = att.step_env(jax.random.PRNGKey(0), st, opt(11))
    assert float(r[0]) == 1.0 and bool(term)          # a goal ends the drill
    # entering a terminal state ends the episode with reward 0
    dfn = make_env(env_config("chainball-11-def", {"optimal_prob": 1.0}))
    _, st = dfn.reset(jax.random.PRNGKey(0))
    st = st._replace(loc=jnp.int32(6))
    _, st, r, term, _ = dfn.step_env(jax.random.PRNGKey(0), st, jnp.asarray(dfn.optimal_actions[6], jnp.int32))
    assert int(st.loc) == 7 and bool(term) and float(r[0]) == 0.0


def test_auto_reset_keeps_the_final_observation():
    env = make_env(env_config("chainball-11-att", {"optimal_prob": 1.0}))
    _, state = env.reset(jax.random.PRNGKey(0))
    state = state._replace(loc=jnp.int32(11))
    opt = jnp.asarray(np.maximum(env.optimal_actions[11], 0), jnp.int32)
    obs, state, r, done, info = env.step(jax.random.PRNGKey(0), state, opt)
    assert bool(done) and bool(info.terminated) and not bool(info.truncated)
    assert np.argmax(np.asarray(info.final_obs[0])) == 12
    assert np.argmax(np.asarray(obs[0])) == 9 and int(state.loc) == 9 and int(state.t) == 0


def test_bad_env_config_names_the_field():
    with pytest.raises(ConfigError, match=r"env.spawn: got 0"):
        env_config("chainball-11", {"spawn": 0})
    with pytest.raises(ConfigError, match=r"env.simplification: got 'papers'; expected one of 'paper'"):
        env_config("chainball-11", {"simplification": "papers"})
    with pytest.raises(ConfigError, match=r"env.roles"):
        env_config("chainball-11-att", {"roles": [2, 7]})
    with pytest.raises(ConfigError, match=r"env.id: got 'chainball-12'"):
        env_config("chainball-12")
    with pytest.raises(ConfigError, match=r"env.flavour: unknown key"):
        env_config("chainball-11", {"flavour": 1})


@pytest.mark.parametrize("env_id", ["chainball-11", "chainball-11-def"])
def test_pettingzoo_parallel_api(env_id):
    env = PettingZooEnv(make_env(env_config(env_id)), render_mode="ansi")
    parallel_api_test(env, num_cycles=200)
    obs, _ = env.reset(seed=3)
    assert set(obs) == set(env.possible_agents)
    assert env.state().shape == (13,)
    assert "[" in env.render()


def test_pettingzoo_is_seeded():
    def play(seed):
        """The episode's observations and rewards, fixed actions: all that varies is what the seed draws."""
        env = PettingZooEnv(make_env(target()))
        obs, _ = env.reset(seed=seed)
        out = [tuple(obs["alice"].tolist())]
        while env.agents:
            obs, r, _, _, _ = env.step({a: 1 for a in env.agents})
            out.append((tuple(obs["alice"].tolist()), r["alice"]))
        return out
    five = play(5)
    assert len(five) == 1 + 90 and play(5) == five                       # the same seed: the same episode
    assert all(play(seed) != five for seed in (6, 7))                    # another seed: another episode


@pytest.mark.parametrize("env_id,greedy", [("chainball-11", False), ("chainball-11", True),
                                           ("chainball-11-att", False), ("chainball-11-def", False)])
def test_exact_policy_return_matches_monte_carlo(env_id, greedy):
    """policy_values on a product policy (random logits) equals the mean return of sampled episodes."""
    from medoe.envs.base import episode_returns
    from medoe.envs.chainball import joint_action_forward, policy_values, product_forward
    from medoe.analysis.equilibrium import most_likely_actions, softmax_probs
    env = make_env(env_config(env_id))
    logits = np.random.default_rng(3).normal(0.0, 1.5, (env.n_agents, env.n_actions, env.n_locations))
    temperature = 0.7
    if greedy:
        exact = policy_values(env.cfg, joint_action_forward(env.table, most_likely_actions(logits)))
    else:
        exact = policy_values(env.cfg, product_forward(env.table, softmax_probs(logits, temperature)))
    table = jnp.asarray(np.moveaxis(logits, 1, 2), jnp.float32)              # [n, L, A]

    def policy(obs, key):
        loc = jnp.argmax(obs[:, 0], axis=-1)
        z = jnp.moveaxis(table[:, loc], 0, 1)                               # [episodes, n, A]
        if greedy:
            return jnp.argmax(z, axis=-1).astype(jnp.int32)
        return jax.random.categorical(key, z / temperature).astype(jnp.int32)
    n = 20_000
    returns = np.asarray(jax.jit(lambda k: episode_returns(env, k, n, policy))(jax.random.PRNGKey(11)))[:, 0]
    sem = returns.std() / np.sqrt(n)
    assert abs(returns.mean() - exact) < 4 * sem + 1e-3
    # the optimal joint action everywhere gives the DP optimum
    best = env.table.reshape(env.n_locations, -1).max(axis=1)
    assert policy_values(env.cfg, best) == pytest.approx(env.dp.best, abs=1e-9)


def test_drill_readings_outside_the_overlap():
    """outside_overlap: differ (never the target's action), share (always), independent (either)."""
    _, x = chainball_tables(target())
    live = {"chainball-11-att": (6, 7), "chainball-11-def": (5, 6)}
    roles = {"chainball-11-att": (2, 3), "chainball-11-def": (0, 1)}
    assert env_config("chainball-11-att").outside_overlap == "share"
    for env_id in live:
        tables = {r: chainball_tables(env_config(env_id, {"outside_overlap": r}))[1]
                  for r in ("differ", "share", "independent")}
        for s in live[env_id]:
            for k, role in enumerate(roles[env_id]):
                if x[s][role] >= 0:
                    assert tables["differ"][s][k] != x[s][role]
                    assert tables["share"][s][k] == x[s][role]
        for r in tables:            # the overlap states are shared in every reading
            overlap = env_config(env_id).overlap_states
            assert all(list(tables[r][s]) == list(x[s][list(roles[env_id])]) for s in overlap)
    # over many seeds, independent coincides with the target's action about 1 time in 4
    same = [chainball_tables(env_config("chainball-11-att", {"outside_overlap": "independent", "table_seed": t}))[1][6][1]
            == chainball_tables(target(table_seed=t))[1][6][3] for t in range(400)]
    assert 0.18 < np.mean(same) < 0.32
