"""QMIX: the monotonic mixer, the episode ring, target updates, a matrix game with a known optimum, and the
runner's guarantees (determinism, resume) for QMIX populations."""

import json
import shutil
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from medoe.algos.qmix import QMIX, Hyper, Mixer, QMIXConfig, _sample_without_replacement
from medoe.core.config import ConfigError
from medoe.envs import env_config, make_env
from medoe.core.nets import NetConfig
from medoe.train.trainers import Trainer
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def small_qmix(**kw):
    base = dict(agent=NetConfig(kind="mlp", hidden=[32], init="torch"), n_envs=4, batch_episodes=8, buffer_episodes=40)
    return QMIXConfig(**{**base, **kw})


def test_mixer_is_monotonic_in_every_agent_q():
    mixer = Mixer(n_agents=3, state_dim=5, embed=8, hyper_embed=16)

    @jax.jit
    def grads(seed):
        k1, k2, k3 = jax.random.split(jax.random.PRNGKey(seed), 3)
        params = mixer.init(k1)
        states = jax.random.normal(k2, (64, 5))
        q = 3.0 * jax.random.normal(k3, (64, 3))
        return jax.vmap(jax.grad(lambda qi, s: Mixer.mix(mixer.weights(params, s), qi)))(q, states)

    for seed in range(3):
        g = grads(seed)
        assert g.shape == (64, 3) and bool(jnp.all(g >= 0.0)) and float(g.max()) > 0.0


@pytest.fixture(scope="module")
def matrix_runs():
    """QMIX on the matrix game with uniform exploration throughout: the state after the first update and after
    200 (the ring of 200 episodes has wrapped many times: 16 episodes per update)."""
    env = make_env(env_config("matrix-game"))
    cfg = small_qmix(n_envs=16, batch_episodes=32, buffer_episodes=200, lr=3e-3, epsilon_start=1.0,
                     epsilon_finish=1.0, standardise_rewards=False, tau=0.05)
    algo = QMIX(cfg, env)
    hp = Hyper.from_config(cfg)
    step = jax.jit(algo.train_step)
    initial = algo.init(jax.random.PRNGKey(0))
    states = [initial]
    for i in range(200):
        state, stats = step(states[-1], hp)
        states = [initial, state] if i == 0 else [*states[:2], state]
    return env, algo, hp, states, stats


def test_qmix_finds_the_optimum_of_a_matrix_game(matrix_runs):
    env, algo, hp, (_, _, final), stats = matrix_runs
    assert float(stats["trained"]) == 1.0
    greedy = tuple(int(a) for a in jnp.argmax(algo.q_table(final.params["actor"])[:, 0], axis=-1))
    assert greedy == env.optimal_joint_action() == (2, 2)
    returns = algo.evaluate(final.params["actor"], hp, jax.random.PRNGKey(1), 8, True, 1.0)
    np.testing.assert_allclose(np.asarray(returns).sum(axis=-1), 8.0)


def test_the_ring_wraps_and_sampling_picks_distinct_committed_episodes(matrix_runs):
    _, _, _, (initial, first, final), _ = matrix_runs
    assert int(first.ring_count) == 16 and int(final.ring_count) == 3200
    # 16 < 32: no gradient step yet, the parameters are the initial ones
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(first.params),
                                                    jax.tree_util.tree_leaves(initial.params)))
    assert int(first.grad_steps) == 0 and int(final.grad_steps) == 199
    assert bool(final.ring.filled.all()) and not bool(first.ring.filled[16:].any())
    picks = jax.vmap(lambda k: _sample_without_replacement(k, 7, 10, 6))(jax.random.split(jax.random.PRNGKey(0), 3000))
    picks = np.asarray(picks)
    assert all(len(set(row)) == 6 for row in picks[:100]) and picks.max() < 7
    freq = np.bincount(picks.ravel(), minlength=7) / picks.size
    np.testing.assert_allclose(freq, 1 / 7, atol=0.01)


@pytest.mark.parametrize("mode", ["soft", "hard"])
def test_target_updates(mode):
    env = make_env(env_config("matrix-game"))
    algo = QMIX(small_qmix(target_update=mode, tau=0.25, hard_update_every=3), env)
    hp = Hyper.from_config(algo.cfg)
    target = {"w": np.zeros(3, np.float32)}
    for step in range(1, 7):
        params = {"w": np.full(3, float(step), np.float32)}
        new = algo.update_target(target, params, step, hp)
        if mode == "soft":
            np.testing.assert_allclose(new["w"], target["w"] + 0.25 * (params["w"] - target["w"]))
        else:
            np.testing.assert_array_equal(new["w"], params["w"] if step % 3 == 0 else target["w"])
        target = new


def test_the_ring_holds_whole_episodes_of_variable_length():
    env = make_env(env_config("chainball-11", {"goal_ends_episode": True, "max_steps": 30}))
    cfg = small_qmix(n_envs=3, n_steps=25, buffer_episodes=400, batch_episodes=4)
    algo = QMIX(cfg, env)
    hp = Hyper.from_config(cfg)
    state = algo.init(jax.random.PRNGKey(1))
    step = jax.jit(algo.train_step)
    for _ in range(8):
        state, _ = step(state, hp)
    count = int(state.ring_count)
    assert count == int(state.episodes.count) > 0 and count < 400
    ring = jax.device_get(state.ring)
    lengths = ring.filled.sum(axis=1)[:count]
    assert lengths.sum() == int(state.episodes.length_sum)
    assert set(lengths) - {30} and (lengths <= 30).all()          # goals end some episodes early
    for i in range(count):
        n = lengths[i]
        assert ring.filled[i, :n].all() and not ring.filled[i, n:].any()   # a contiguous prefix
        # terminated only at a goal: a short episode ends terminated, a time-limit one does not
        assert ring.terminated[i, :n - 1].sum() == 0
        assert bool(ring.terminated[i, n - 1]) == (n < 30)
        # the observation after the last step is stored: after a goal, the goal's location
        if n < 30:
            assert ring.obs[i, n, 0] in (0, 12)
    # the team reward is the sum of the agents' rewards: +-4 for a goal in Chainball, else 0
    assert set(np.unique(ring.reward[:count])) <= {-4.0, 0.0, 4.0}
    assert (np.asarray(state.staging_t) <= 30).all()


def test_config_errors_name_the_field():
    with pytest.raises(ConfigError, match=r"algo\.name: got 'qmx'; expected one of ippo, mappo, qmix"):
        load_config(ROOT / "configs/chainball/qmix.yaml", ["algo.name=qmx"])
    with pytest.raises(ConfigError, match=r"algo\.agent\.kind: got 'tabular'"):
        load_config(ROOT / "configs/chainball/qmix.yaml", ["algo.agent.kind=tabular"])
    with pytest.raises(ConfigError, match=r"algo\.lr_actor: unknown key"):
        load_config(ROOT / "configs/chainball/qmix.yaml", ["algo.lr_actor=0.1"])
    with pytest.raises(ConfigError, match=r"sweep\.algo\.ent_coef: unknown field; allowed: the per-run hyperparameters algo\.lr"):
        load_config(ROOT / "configs/chainball/qmix.yaml", ["sweep={algo.ent_coef: [0.1]}"])


QUICK = ["total_steps=1440", "eval.period=720", "eval.episodes=10", "checkpoint.period=720", "log.progress=off",
         "log.tensorboard=false", "algo.agent.hidden=[16, 16]", "algo.mixer_embed=8", "algo.hypernet_embed=8",
         "algo.n_envs=2", "algo.train_steps=2", "algo.batch_episodes=2", "algo.buffer_episodes=8",
         "algo.epsilon_anneal_steps=2000"]


def _qmix_run(tmp_path, name, *overrides):
    cfg = load_config(ROOT / "configs/chainball/qmix.yaml", [*QUICK, *overrides])
    out = tmp_path / name
    summary = Trainer(cfg, out).run()
    return out, summary


def test_qmix_populations_are_deterministic_and_resumable(tmp_path):
    a, sa = _qmix_run(tmp_path, "a", "seeds=4")
    assert (a / "run-000" / "metrics.jsonl").read_bytes() != (a / "run-001" / "metrics.jsonl").read_bytes()
    first = [json.loads(line) for line in (a / "run-000" / "metrics.jsonl").read_text().splitlines()]
    assert first[-1]["train/trained"] == 1.0 and "train/loss" in first[-1]
    # a copy without its final checkpoint and summary resumes from the middle one and computes the second half
    # again: byte for byte the same as the first time (so the same config and seed give the same run)
    b = tmp_path / "b"
    shutil.copytree(a, b)
    finals = sorted((b / "checkpoints").glob("update-*.npz"))
    assert len(finals) == 2
    finals[-1].unlink()
    (b / "summary.json").unlink()
    for run in b.glob("run-*"):                            # the rows after the checkpoint are computed again
        rows = (run / "metrics.jsonl").read_text().splitlines(keepends=True)
        (run / "metrics.jsonl").write_text("".join(r for r in rows if json.loads(r)["step"] <= 720))
    cfg = load_config(b / "config.yaml")
    resumed = Trainer(cfg, b, resume=True).run()
    assert resumed.values("eval/normalised_return") == sa.values("eval/normalised_return")
    for run in ("run-000", "run-003"):
        assert (a / run / "metrics.jsonl").read_bytes() == (b / run / "metrics.jsonl").read_bytes()


def test_joint_table_loss_equals_the_per_sample_loss():
    """On Chainball (every agent observes the state) Q_tot per (state, joint action) gives the per-sample loss
    and gradients, on a real ring after a few updates."""
    env = make_env(env_config("chainball-11"))
    cfgs = [small_qmix(n_envs=4, batch_episodes=8, buffer_episodes=40, joint_table=j) for j in (True, False)]
    fast, slow = QMIX(cfgs[0], env), QMIX(cfgs[1], env)
    assert fast.joint_cells and not slow.joint_cells
    hp = Hyper.from_config(cfgs[0])
    state = fast.init(jax.random.PRNGKey(3))
    step = jax.jit(fast.train_step)
    for _ in range(4):
        state, _ = step(state, hp)
    target = jax.tree_util.tree_map(lambda x: x * 0.9, state.params)      # targets that differ from the online nets
    idx = _sample_without_replacement(jax.random.PRNGKey(5), state.ring_count, 40, 8)
    batch = jax.tree_util.tree_map(lambda x: x[idx], state.ring)
    reward = batch.reward - 0.1
    for double_q in (True, False):
        f, s = (QMIX(QMIXConfig(**{**c.__dict__, "double_q": double_q}), env) for c in cfgs)
        (lf, sf), gf = jax.jit(jax.value_and_grad(f.loss, has_aux=True))(state.params, target, batch, reward, hp)
        (ls, ss), gs = jax.jit(jax.value_and_grad(s.loss, has_aux=True))(state.params, target, batch, reward, hp)
        np.testing.assert_allclose(lf, ls, rtol=1e-5)
        for k in sf:
            np.testing.assert_allclose(sf[k], ss[k], rtol=1e-5, atol=1e-6)
        for a, b in zip(jax.tree_util.tree_leaves(gf), jax.tree_util.tree_leaves(gs)):
            np.testing.assert_allclose(a, b, rtol=2e-4, atol=1e-6)


def test_a_fine_tuning_start_is_refused_for_qmix():
    """QMIX is a from-scratch baseline (``QMIXConfig.fine_tunes`` is false): the one factory refuses a zoo start
    (or its pieces) in one line naming the algorithm, before anything is built."""
    from medoe.algos import FineTunePieces, make_algo
    from medoe.algos.medoe import FineTuneStart
    cfg = load_config(ROOT / "configs/chainball/qmix.yaml")
    env = make_env(cfg.env)
    message = r"^algo\.name: got 'qmix' for fine-tuning; QMIX is a from-scratch baseline \(fine-tuning from the zoo"
    with pytest.raises(ConfigError, match=message):
        make_algo(cfg.algo, env, FineTuneStart({"actor": np.zeros((1, 2))}))
    with pytest.raises(ConfigError, match=message):
        make_algo(cfg.algo, env, pieces=FineTunePieces(doe="table"))
    assert make_algo(cfg.algo, env).steps_per_update == cfg.algo.n_envs * make_algo(cfg.algo, env).n_steps
