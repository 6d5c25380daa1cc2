"""The PPO core: GAE against hand-computed values, the two loss forms, shapes of IPPO/MAPPO/MLP updates."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from medoe.algos.ppo import PPO, Hyper, PPOConfig, lr_scale
from medoe.algos.rollout import gae
from medoe.algos.samples import Batch, CriticSamples, Samples
from medoe.envs import env_config, make_env
from medoe.core.nets import NetConfig


def hand_gae(r, v, nv, done, term, gamma, lam, leak=False):
    T = len(r)
    adv, ret = np.zeros(T), np.zeros(T)
    a_next, g_next = 0.0, nv[-1]
    for t in reversed(range(T)):
        boot = 0.0 if term[t] else nv[t]
        delta = r[t] + gamma * boot - v[t]
        a_next = delta + gamma * lam * (a_next if leak else (1 - done[t]) * a_next)
        g = r[t] + gamma * (0.0 if term[t] else (nv[t] if done[t] else g_next))
        adv[t], ret[t] = a_next, g
        g_next = g
    return adv, ret


def test_gae_hand_computed_case():
    # 5 steps; the episode ends at t=1 (terminated) and the window ends mid-episode.
    r = np.array([0.0, 1.0, 0.0, 0.0, -1.0])
    v = np.array([0.5, 0.8, 0.1, 0.2, 0.3])
    nv = np.array([0.8, 9.9, 0.2, 0.3, 0.4])       # 9.9 is the final obs value: must not be used (terminated)
    done = np.array([0, 1, 0, 0, 0])
    gamma, lam = 0.9, 0.8
    # by hand: t=4: delta = -1 + .9*.4 - .3 = -0.94; A4 = -0.94; G4 = -1 + .9*.4 = -0.64
    # t=3: delta = 0 + .9*.3 - .2 = .07; A3 = .07 + .72*(-0.94) = -0.6068; G3 = .9*(-0.64) = -0.576
    # t=2: delta = .9*.2 - .1 = .08; A2 = .08 + .72*(-0.6068) = -0.356896; G2 = .9*(-0.576) = -0.5184
    # t=1: terminated: delta = 1 - .8 = .2; A1 = .2 (cut); G1 = 1
    # t=0: delta = .9*.8 - .5 = .22; A0 = .22 + .72*.2 = .364; G0 = 0 + .9*1 = .9
    expected_adv = [0.364, 0.2, -0.356896, -0.6068, -0.94]
    expected_ret = [0.9, 1.0, -0.5184, -0.576, -0.64]
    adv, ret = gae(jnp.array(r), jnp.array(v), jnp.array(nv), jnp.array(done, bool), jnp.array(done, bool),
                   gamma, lam)
    np.testing.assert_allclose(adv, expected_adv, rtol=1e-5)
    np.testing.assert_allclose(ret, expected_ret, rtol=1e-5)
    np.testing.assert_allclose(adv, hand_gae(r, v, nv, done, done, gamma, lam)[0], rtol=1e-5)


def test_gae_truncation_bootstraps_and_reference_leak():
    rng = np.random.default_rng(0)
    T = 7
    r, v, nv = rng.normal(size=T), rng.normal(size=T), rng.normal(size=T)
    done = np.array([0, 0, 1, 0, 0, 1, 0])
    term = np.array([0, 0, 0, 0, 0, 1, 0])          # t=2 is a time-limit end: bootstrap from its final value
    for leak in (False, True):
        adv, ret = gae(jnp.array(r), jnp.array(v), jnp.array(nv), jnp.array(done, bool), jnp.array(term, bool),
                       0.99, 0.95, leak=leak)
        exp_adv, exp_ret = hand_gae(r, v, nv, done, term, 0.99, 0.95, leak=leak)
        np.testing.assert_allclose(adv, exp_adv, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(ret, exp_ret, rtol=1e-5, atol=1e-6)
    # batched over trailing axes
    adv_b, _ = gae(jnp.tile(jnp.array(r)[:, None, None], (1, 3, 2)), jnp.tile(jnp.array(v)[:, None, None], (1, 3, 2)),
                   jnp.tile(jnp.array(nv)[:, None, None], (1, 3, 2)), jnp.tile(jnp.array(done, bool)[:, None], (1, 3)),
                   jnp.tile(jnp.array(term, bool)[:, None], (1, 3)), 0.99, 0.95)
    np.testing.assert_allclose(adv_b[:, 1, 0], hand_gae(r, v, nv, done, term, 0.99, 0.95)[0], rtol=1e-5, atol=1e-6)


def _batch(algo, key):
    state = algo.init(key)
    params = jax.tree_util.tree_map(lambda x: 0.5 * jax.random.normal(key, x.shape), state.params)
    state = state._replace(params=params)
    hp = Hyper.from_config(algo.cfg)
    _, obs, _, traj, _ = algo.rollout(state, hp, key)
    adv, ret, _ = algo.advantages(params["critic"], traj, obs, jax.vmap(algo.env.global_state)(state.env_state), hp)
    flat = lambda x: x.reshape((algo.batch_size,) + x.shape[2:])
    samples = Samples(actor_in=flat(traj.actor_in), action=flat(traj.action), logp=flat(traj.logp),
                      adv=flat(adv), critic_in=flat(traj.critic_in), returns=flat(ret))
    return params, hp, samples


@pytest.mark.parametrize("name", ["ippo", "mappo"])
def test_cell_losses_equal_per_sample_losses(name):
    env = make_env(env_config("chainball-11"))
    cfg = PPOConfig(name=name, n_envs=16, n_steps=8)
    fast, slow = PPO(cfg, env), PPO(cfg, env, cell_losses=False)
    params, hp, s = _batch(fast, jax.random.PRNGKey(3))
    moved = jax.tree_util.tree_map(lambda x: x + 0.3 * jax.random.normal(jax.random.PRNGKey(4), x.shape), params)
    results = []
    for algo in (fast, slow):
        data = Batch(algo.actor_data(params["actor"], {}, s, hp), algo.critic_data(s.critic_in, s.returns))
        (loss, stats), grads = jax.value_and_grad(algo.loss, has_aux=True)(moved, data, hp, algo.batch_size)
        results.append((loss, stats, grads))
    (l1, s1, g1), (l2, s2, g2) = results
    np.testing.assert_allclose(l1, l2, rtol=1e-5)
    for k in s1:
        np.testing.assert_allclose(s1[k], s2[k], rtol=1e-4, atol=1e-6, err_msg=k)
    for a, b in zip(jax.tree_util.tree_leaves(g1), jax.tree_util.tree_leaves(g2)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("name,kind", [("ippo", "tabular"), ("mappo", "tabular"),
                                       pytest.param("ippo", "mlp", marks=pytest.mark.slow),   # 22 s; mappo-mlp
                                       ("mappo", "mlp")])                                   # guards MLP networks
def test_train_step_runs_and_changes_params(name, kind):
    env = make_env(env_config("chainball-11"))
    net = NetConfig(kind=kind, hidden=[16, 8])
    cfg = PPOConfig(name=name, actor=net, critic=net, n_epochs=2, n_minibatches=2)
    algo = PPO(cfg, env)
    state = algo.init(jax.random.PRNGKey(0))
    new, stats = jax.jit(algo.train_step)(state, Hyper.from_config(cfg))
    assert int(new.update) == 1
    assert set(stats) == {"actor_loss", "critic_loss", "entropy", "approx_kl", "clip_frac"}
    changed = [not np.allclose(a, b) for a, b in zip(jax.tree_util.tree_leaves(state.params),
                                                     jax.tree_util.tree_leaves(new.params))]
    assert all(changed)
    n_critics = 1 if name == "mappo" else env.n_agents
    assert jax.tree_util.tree_leaves(new.params["critic"])[0].shape[0] == n_critics
    assert all(np.isfinite(float(v)) for v in stats.values())


def test_peer_options_default_to_the_algorithm_as_it_was():
    """activation, anneal_lr, share_parameters, vf_coef, clip_value, advantage_norm: at their defaults one update
    is bit-identical to the update written without them (here: the same config with the options spelled out
    at their defaults, and the plain squared error the default vf_coef 2.0 stands for), hashes unchanged."""
    from medoe.core.config import config_hash, to_dict
    env = make_env(env_config("chainball-11"))
    net = NetConfig(kind="mlp", hidden=[16])
    plain = PPOConfig(actor=net, critic=net, n_minibatches=2)
    spelled = dataclasses.replace(plain, activation="relu", anneal_lr=False, share_parameters=False, vf_coef=2.0,
                                  clip_value=False, advantage_norm="batch")
    assert config_hash(plain) == config_hash(spelled)
    assert "activation" in to_dict(plain)
    outs = [jax.jit(PPO(c, env).train_step)(PPO(c, env).init(jax.random.PRNGKey(0)), Hyper.from_config(c))[0].params
            for c in (plain, spelled)]
    for a, b in zip(jax.tree_util.tree_leaves(outs[0]), jax.tree_util.tree_leaves(outs[1])):
        np.testing.assert_array_equal(a, b)
    assert config_hash(dataclasses.replace(plain, activation="tanh")) != config_hash(plain)


def test_shared_parameters_are_one_network_for_every_agent():
    env = make_env(env_config("chainball-11"))
    net = NetConfig(kind="mlp", hidden=[16])
    cfg = PPOConfig(actor=net, critic=net, share_parameters=True, agent_id=True, n_minibatches=2)
    algo = PPO(cfg, env)
    state = algo.init(jax.random.PRNGKey(0))
    w = state.params["actor"]["layers"][0]["w"]
    assert w.shape == (env.obs_dim + env.n_agents, 16)            # no agent axis; the one-hot id in the input
    obs = state.obs
    log_pi = algo.log_policy(state.params["actor"], algo.actor_input(obs), 1.0)
    # agent i's policy is the one network on (observation, one-hot i)
    x = jnp.concatenate([obs[:, 1], jnp.broadcast_to(jnp.eye(env.n_agents)[1], obs[:, 1].shape[:-1] + (env.n_agents,))],
                        axis=-1)
    np.testing.assert_allclose(log_pi[:, 1], algo.actor.log_policy(state.params["actor"], x, 1.0), rtol=1e-6)
    new, stats = jax.jit(algo.train_step)(state, Hyper.from_config(cfg))
    assert new.params["actor"]["layers"][0]["w"].shape == w.shape and np.isfinite(float(stats["actor_loss"]))
    with pytest.raises(Exception, match="algo.share_parameters: true in fine-tuning"):
        PPO(cfg, env, prior=True)
    with pytest.raises(Exception, match="agent_id: true needs algo.share_parameters"):
        from medoe.core.config import from_dict
        from medoe.train.config import TrainConfig
        from_dict(TrainConfig, {"algo": {"name": "ippo", "agent_id": True}})


def test_linear_lr_annealing_follows_the_run_update_count():
    env = make_env(env_config("chainball-11"))
    cfg = PPOConfig(anneal_lr="linear", n_envs=4, n_steps=5)            # 20 steps per update
    algo = PPO(cfg, env, total_steps=200)                                # 10 updates
    assert [float(lr_scale(algo.cfg, algo.total_updates, u)) for u in (0, 5, 9, 10)] == pytest.approx([1.0, 0.5, 0.1, 0.0])
    state, hp = algo.init(jax.random.PRNGKey(0)), Hyper.from_config(cfg)
    last = state._replace(update=jnp.int32(10))       # a resumed run knows its update count: at the end lr is 0
    new, stats = jax.jit(algo.train_step)(last, hp)
    assert float(stats["lr_scale"]) == 0.0
    for a, b in zip(jax.tree_util.tree_leaves(last.params), jax.tree_util.tree_leaves(new.params)):
        np.testing.assert_array_equal(a, b)
    unannealed = PPO(cfg, env)                          # acting and analysis need no budget; an update does
    with pytest.raises(Exception, match="anneal_lr: 'linear' needs the run's total_steps"):
        jax.eval_shape(unannealed.train_step, state, hp)


def test_clipped_value_loss_is_the_larger_error():
    env = make_env(env_config("chainball-11"))
    net = NetConfig(kind="tabular")
    cfg = PPOConfig(critic=net, clip_value=True, vf_coef=0.5, clip_eps=0.1)
    algo = PPO(cfg, env)
    assert not algo.critic_cells                      # the per-sample form: each sample's old value counts
    params = algo.init(jax.random.PRNGKey(0)).params["critic"]        # zero tables: V = 0 everywhere
    critic_in = jnp.zeros((3, env.n_agents), jnp.int32)
    returns = jnp.array([[1.0] * env.n_agents, [0.05] * env.n_agents, [-1.0] * env.n_agents])
    old = jnp.array([[0.5] * env.n_agents, [0.0] * env.n_agents, [0.0] * env.n_agents])
    loss = algo.critic_loss(params, CriticSamples(critic_in=critic_in, returns=returns, old_values=old), 3, 0.1)
    # V = 0; clipped V = old + clip(0 - old, +-0.1) = 0.4, 0, 0: errors max((1-0)^2, (1-0.4)^2) = 1, 0.0025, 1
    np.testing.assert_allclose(loss, np.full(env.n_agents, (1 + 0.0025 + 1) / 3), rtol=1e-6)


def test_tabular_needs_one_hot_observations():
    env = make_env(env_config("chainball-11"))
    env.one_hot_obs = False
    with pytest.raises(Exception, match="algo.actor.kind"):
        PPO(PPOConfig(), env)


@pytest.mark.parametrize("shape", [(13, 64), (64, 64), (256, 128), (7, 3)])
def test_orthogonal_init(shape):
    from medoe.core.nets import orthogonal
    w = np.asarray(orthogonal(jax.random.PRNGKey(0), shape, 1.0), np.float64)
    small = min(shape)
    gram = w.T @ w if shape[0] >= shape[1] else w @ w.T
    np.testing.assert_allclose(gram, np.eye(small), atol=1e-5)
    w2 = np.asarray(orthogonal(jax.random.PRNGKey(0), shape, 2.0))
    np.testing.assert_allclose(w2, 2 * w, rtol=1e-6, atol=1e-7)
    assert not np.allclose(w, orthogonal(jax.random.PRNGKey(1), shape, 1.0))


def _finetune_pieces(algo, params, key):
    """A behaviour prior (moved away from the actors) and a DoE table with values across (0, 1)."""
    prior = jax.tree_util.tree_map(lambda x: x + 0.4 * jax.random.normal(key, x.shape), params["actor"])
    table = jax.random.uniform(jax.random.fold_in(key, 1), (algo.n_agents, algo.env.obs_dim))
    return {"prior": prior, "doe": {"table": table}}


@pytest.mark.parametrize("behaviour", ["stored", "reference_linear"])
def test_modulated_cell_losses_equal_per_sample_losses(behaviour):
    from medoe.algos.medoe import ModulationConfig
    env = make_env(env_config("chainball-11"))
    cfg = PPOConfig(n_envs=16, n_steps=8, kl_coef=0.005,
                    medoe=ModulationConfig(temp_boost=4, ent_boost=36, kl_boost=36, clip_boost=2,
                                           behaviour_temperature=behaviour))
    fast, slow = PPO(cfg, env, prior=True, doe="table"), PPO(cfg, env, cell_losses=False, prior=True, doe="table")
    key = jax.random.PRNGKey(5)
    state = fast.init(key)
    params = jax.tree_util.tree_map(lambda x: 0.5 * jax.random.normal(key, x.shape), state.params)
    frozen = _finetune_pieces(fast, params, key)
    state = state._replace(params=params, frozen=frozen)
    hp = Hyper.from_config(cfg)
    _, obs, _, traj, _ = fast.rollout(state, hp, key)
    adv, ret, _ = fast.advantages(params["critic"], traj, obs, None, hp)
    flat = lambda x: x.reshape((fast.batch_size,) + x.shape[2:])
    s = Samples(actor_in=flat(traj.actor_in), action=flat(traj.action), logp=flat(traj.logp), adv=flat(adv),
                critic_in=flat(traj.critic_in), returns=flat(ret))
    s = s._replace(doe=fast.modulation.expertise(frozen["doe"], s.actor_in))
    s = s._replace(prior_log_pi=fast.log_policy(frozen["prior"], s.actor_in, fast.policy_temperature(hp)))
    logp, weight = fast.modulation.importance(params["actor"], s, hp)
    s = s._replace(logp=logp, weight=weight)
    assert float(s.weight.min()) < 0.95 and float(s.weight.max()) > 1.05      # weights really vary
    moved = jax.tree_util.tree_map(lambda x: x + 0.3 * jax.random.normal(jax.random.PRNGKey(4), x.shape), params)
    results = []
    for algo in (fast, slow):
        data = Batch(algo.actor_data(params["actor"], frozen, s, hp), algo.critic_data(s.critic_in, s.returns, s.weight))
        results.append(jax.value_and_grad(algo.loss, has_aux=True)(moved, data, hp, algo.batch_size))
    ((l1, s1), g1), ((l2, s2), g2) = results
    np.testing.assert_allclose(l1, l2, rtol=1e-5)
    for k in s1:
        np.testing.assert_allclose(s1[k], s2[k], rtol=1e-4, atol=1e-6, err_msg=k)
    for a, b in zip(jax.tree_util.tree_leaves(g1), jax.tree_util.tree_leaves(g2)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("kind", ["tabular", pytest.param("mlp", marks=pytest.mark.slow)])   # mlp: 23 s; the
def test_modulation_with_unit_boosts_is_plain_ppo(kind):     # tabular form and the host loop's MEDoE test guard it
    """Naive STC inside a MEDoE population: every boost 1 and kappa 0 give the IPPO update."""
    env = make_env(env_config("chainball-11"))
    net = NetConfig(kind=kind, hidden=[16])
    cfg = PPOConfig(actor=net, critic=net, n_epochs=4)
    plain = PPO(cfg, env)
    modulated = PPO(cfg, env, prior=True, doe="table" if kind == "tabular" else "mlp", doe_hidden=(8,))
    key = jax.random.PRNGKey(2)
    state = plain.init(key)
    params = jax.tree_util.tree_map(lambda x: x + 0.3 * jax.random.normal(key, x.shape), state.params)
    state = state._replace(params=params)
    doe = ({"table": jax.random.uniform(key, (env.n_agents, env.obs_dim))} if kind == "tabular" else
           {"mlp": jax.vmap(modulated.modulation.doe_net.init)(jax.random.split(key, env.n_agents))})
    hp = Hyper.from_config(cfg)
    new_plain, _ = jax.jit(plain.train_step)(state, hp)
    new_mod, stats = jax.jit(modulated.train_step)(state._replace(frozen={"prior": params["actor"], "doe": doe}), hp)
    np.testing.assert_allclose(float(stats["imp_weight_min"]), 1.0, atol=1e-6)
    for a, b in zip(jax.tree_util.tree_leaves(new_plain.params), jax.tree_util.tree_leaves(new_mod.params)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_medoe_coefficients_follow_the_paper():
    from medoe.algos.medoe import ModulationConfig
    env = make_env(env_config("chainball-11"))
    cfg = PPOConfig(ent_coef=0.004, kl_coef=0.005, medoe=ModulationConfig(temp_boost=4, ent_boost=36, kl_boost=36))
    algo = PPO(cfg, env, prior=True, doe="table")
    hp = Hyper.from_config(cfg)
    d = jnp.array([0.0, 1.0])
    alpha, kappa, eps = algo.coefficients(hp, d)
    from medoe.algos import medoe
    np.testing.assert_allclose(medoe.acting_temperature(hp, d), [2.0, 0.5], rtol=1e-6)
    np.testing.assert_allclose(algo.policy_temperature(hp), 0.5, rtol=1e-6)
    np.testing.assert_allclose(alpha, [0.004 * 6, 0.004 / 6], rtol=1e-5)
    np.testing.assert_allclose(kappa, [0.005 / 6, 0.005 * 6], rtol=1e-5)
    np.testing.assert_allclose(eps, [0.1, 0.1], rtol=1e-6)


@pytest.mark.parametrize("mode", ["reservoir", "first"])
def test_experience_buffer(mode):
    from medoe.algos.rollout import Experience, reservoir_add
    size, n = 50, 2000
    buf = Experience(jnp.full((size,), -1, jnp.int32), jnp.int32(0))
    items = jnp.arange(n, dtype=jnp.int32)
    for chunk in range(0, n, 100):
        buf = reservoir_add(buf, items[chunk:chunk + 100], jax.random.PRNGKey(chunk), mode)
    kept = np.asarray(buf.data)
    assert int(buf.seen) == n and len(set(kept.tolist())) == size and kept.min() >= 0
    if mode == "first":
        assert sorted(kept.tolist()) == list(range(size))
    else:   # a uniform sample of the whole stream: its mean is near the stream's, not the start's
        assert abs(kept.mean() - n / 2) < 0.25 * n and kept.max() > n / 2
