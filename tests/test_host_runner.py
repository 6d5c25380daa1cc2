"""The host-stepped training loop on VMAS football's vmas backend: outputs, determinism, kill-and-resume, MAPPO, starting
from given parameters (the curriculum's fine-tuning path), and ``medoe train`` choosing it."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("vmas")

from helpers import kill_at_first_file  # noqa: E402

from medoe.train.steppers.host import HostStepper  # noqa: E402
from medoe.train.trainers import HostTrainer  # noqa: E402
from medoe.train.trainers import make_trainer  # noqa: E402
from medoe.core.io import read_jsonl  # noqa: E402
from medoe.train.checkpoints import load_checkpoint  # noqa: E402
from medoe.train.config import load_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# 2 runs x 4 envs x 8 steps = 32 steps per run per update; small networks, short episodes
TINY = ["seeds=2", "algo.n_envs=4", "algo.n_steps=8", "algo.actor.hidden=[32]", "algo.critic.hidden=[32]",
        "env.max_steps=40", "eval.episodes=2", "log.progress=off", "env.backend=vmas"]


def tiny(*overrides, config="configs/football/attack.yaml"):
    return load_config(ROOT / config, [*TINY, "total_steps=64", "eval.period=32", "checkpoint.period=32",
                                       *overrides])


def run_and_check_outputs(cfg, out, cls):
    """make_trainer's choice of stepper (``cls``) trains ``cfg`` into ``out`` and writes the trainer's outputs."""
    trainer = make_trainer(cfg, out)
    assert isinstance(trainer.stepper, cls)
    summary = trainer.run()
    for name in ("config.yaml", "population.json", "summary.json"):
        assert (out / name).is_file()
    assert load_config(out / "config.yaml") == cfg
    assert list((out / "tensorboard").iterdir())
    assert summary.runs == 2 and summary.algo == cfg.algo.name and summary.env == cfg.env.id
    assert summary.timing["training_env_steps_per_s"] > 0
    return trainer, summary


def test_a_tiny_run_writes_the_trainers_outputs(tmp_path):
    out = tmp_path / "a"
    run_and_check_outputs(tiny(), out, HostStepper)
    rows = read_jsonl(out / "run-001" / "metrics.jsonl")
    assert [r["step"] for r in rows] == [0, 32, 64]
    for key in ("eval/team_return", "eval/normalised_return", "eval/return/LF", "eval/return/RF"):
        assert key in rows[0]
    for key in ("train/actor_loss", "train/critic_loss", "train/entropy", "train/approx_kl", "train/clip_frac",
                "train/episodes"):
        assert key in rows[1]
    assert 0.0 <= rows[-1]["eval/normalised_return"] <= 1.0
    assert [p.name for p in sorted((out / "checkpoints").glob("*.npz"))] == ["update-000000001.npz",
                                                                          "update-000000002.npz"]
    update, state = load_checkpoint(out)
    assert update == 2 and state["state"]["params"]["actor"]["layers"]["0"]["w"].shape == (2, 2, 36, 32)
    pop = json.loads((out / "population.json").read_text())
    assert pop["environments"] == 8 and pop["simulator_device"] == "cpu"
    # resumed from its first checkpoint, as after a kill there: the rows up to it are the uninterrupted run's,
    # the environments reset after it (a kill itself: test_runner's SIGKILL test)
    from PIL import Image
    from medoe.cli import main
    before = {run: read_jsonl(out / run / "metrics.jsonl") for run in ("run-000", "run-001")}
    (out / "checkpoints" / "update-000000002.npz").unlink()
    (out / "summary.json").unlink()
    assert main(["train", "--resume", str(out), "--progress", "off"]) == 0
    for run, ref_rows in before.items():
        rows = read_jsonl(out / run / "metrics.jsonl")
        assert [r["step"] for r in rows] == [0, 32, 64] and rows[:2] == ref_rows[:2]
    assert load_checkpoint(out)[0] == 2
    # medoe render on the host run: run 1's latest checkpoint plays an episode of the (40-step) drill
    assert main(["render", str(out), "--run", "1", "--no-mp4", "--out", str(tmp_path / "drill.gif")]) == 0
    assert 1 <= Image.open(tmp_path / "drill.gif").n_frames <= 40 and not (tmp_path / "drill.mp4").exists()
    # a checkpoint from another config (its networks) is refused naming the weights and both shapes
    import medoe
    from medoe.core.config import ConfigError
    text = (out / "config.yaml").read_text()
    assert text.count("hidden: [32]") == 2
    (out / "config.yaml").write_text(text.replace("hidden: [32]", "hidden: [48]"))
    with pytest.raises(ConfigError, match=r"has shape .*32.*, the config's network needs .*48.*another config"):
        medoe.load_run(out, run=1)


@pytest.mark.product_xla
def test_same_config_and_seed_give_identical_results(tmp_path):
    a = make_trainer(tiny(), tmp_path / "a")
    a.run()
    b = make_trainer(tiny(), tmp_path / "b")
    b.run()
    for run in ("run-000", "run-001"):
        assert (tmp_path / "a" / run / "metrics.jsonl").read_bytes() == \
            (tmp_path / "b" / run / "metrics.jsonl").read_bytes()
    _, sa = load_checkpoint(tmp_path / "a")
    _, sb = load_checkpoint(tmp_path / "b")
    wa, wb = sa["state"]["params"]["critic"]["layers"]["1"]["w"], sb["state"]["params"]["critic"]["layers"]["1"]["w"]
    assert np.array_equal(wa, wb)
    assert not np.array_equal(wa[0], wa[1])         # runs differ by seed


@pytest.mark.slow   # 15-20 s (a subprocess importing torch); a host run resumed from a checkpoint: the tiny
def test_a_killed_run_resumes_from_its_checkpoint(tmp_path):  # run's test above; a SIGKILL: test_runner's
    overrides = [*TINY, "total_steps=192", "eval.period=64", "checkpoint.period=64", "log.progress=lines"]
    config = str(ROOT / "configs/football/attack.yaml")
    ref = tmp_path / "ref"
    make_trainer(load_config(config, [*overrides, "log.progress=off"]), ref).run()

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "medoe.cli", "train", config, *overrides, "--out", str(out)]
    kill_at_first_file(cmd, out, "checkpoints/update-*.npz", timeout=300)
    kept = sorted((out / "checkpoints").glob("update-*.npz"))
    assert kept, "no checkpoint was written before the kill"
    assert not (out / "summary.json").exists(), "the run finished before it could be killed"
    at_kill = load_checkpoint(out)[0] * 32

    from medoe.cli import main
    assert main(["train", "--resume", str(out), "--progress", "off"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps_per_run"] == 192
    for run in ("run-000", "run-001"):
        rows, ref_rows = read_jsonl(out / run / "metrics.jsonl"), read_jsonl(ref / run / "metrics.jsonl")
        assert [r["step"] for r in rows] == [0, 64, 128, 192]
        # up to the checkpoint the run is the uninterrupted one; after it, environments were reset
        assert [r for r in rows if r["step"] <= at_kill] == [r for r in ref_rows if r["step"] <= at_kill]
    assert load_checkpoint(out)[0] == 6


def test_mappo_and_a_given_start(tmp_path):
    from medoe.algos.medoe import FineTuneStart
    cfg = tiny("total_steps=32", "eval.at_start=false", config="configs/football/mappo.yaml")
    first = make_trainer(cfg, tmp_path / "m")
    summary = first.run()
    assert summary.algo == "mappo" and summary.env == "football"
    critic = first.final_states.params["critic"]["layers"][0]["w"]
    assert critic.shape == (2, 1, 36, 32)               # one centralised critic on the 36-feature state
    # fine-tuning path: runs start from given parameters
    start = FineTuneStart(jax_tree_numpy(first.final_states.params))
    second = make_trainer(cfg, tmp_path / "ft", start=start)
    np.testing.assert_array_equal(np.asarray(second.fresh_states.params["actor"]["layers"][0]["w"]),
                                  np.asarray(first.final_states.params["actor"]["layers"][0]["w"]))


def jax_tree_numpy(tree):
    import jax
    return jax.tree_util.tree_map(np.asarray, tree)


def test_make_trainer_keeps_the_jax_runner_for_jax_envs(tmp_path):
    from medoe.train.steppers.compiled import CompiledStepper
    from medoe.train.trainers import is_host_config, stepper_for
    cfg = load_config(ROOT / "configs/chainball/ippo.yaml", ["seeds=1", "total_steps=64", "log.progress=off"])
    assert not is_host_config(cfg) and is_host_config(tiny())
    # the environment alone picks the stepper: one host stepper for every algorithm
    assert stepper_for(cfg) is CompiledStepper and stepper_for(tiny()) is stepper_for(qmix_tiny()) is HostStepper


# QMIX: 2 runs x 2 envs x 16 steps = 32 steps per run per update, 12-step episodes, a ring of 8 episodes
QMIX_TINY = ["seeds=2", "algo.agent.hidden=[16]", "algo.hypernet_embed=8", "algo.mixer_embed=8", "algo.n_envs=2",
             "algo.n_steps=16", "algo.train_steps=1", "algo.batch_episodes=2", "algo.buffer_episodes=8",
             "env.max_steps=12", "eval.episodes=2", "log.progress=off", "total_steps=64", "eval.period=32",
             "checkpoint.period=32", "env.backend=vmas"]


def qmix_tiny(*overrides):
    return load_config(ROOT / "configs/football/qmix.yaml", [*QMIX_TINY, *overrides])


def test_qmix_on_football_writes_the_outputs_and_is_deterministic(tmp_path):
    out = tmp_path / "a"
    trainer, _ = run_and_check_outputs(qmix_tiny(), out, HostStepper)
    for run in ("run-000", "run-001"):
        rows = read_jsonl(out / run / "metrics.jsonl")
        assert [r["step"] for r in rows] == [0, 32, 64]
        for key in ("eval/team_return", "eval/normalised_return", "eval/return/LB", "eval/return/RF"):
            assert key in rows[0]
        for key in ("train/loss", "train/td_abs", "train/epsilon", "train/buffer_episodes", "train/trained",
                    "train/episodes", "train/episode_length"):
            assert key in rows[1]
        assert rows[2]["train/trained"] == 1.0 and rows[1]["train/epsilon"] > rows[2]["train/epsilon"]
    # every completed episode went into the run's ring (8 slots: none has wrapped yet)
    done = [sum(r.get("train/episodes", 0) for r in read_jsonl(out / run / "metrics.jsonl"))
            for run in ("run-000", "run-001")]
    assert done == [4, 4] and np.asarray(trainer.final_states.ring_count).tolist() == done
    assert np.asarray(trainer.final_states.ring.filled).sum(axis=(1, 2)).tolist() == [4 * 12] * 2
    update, state = load_checkpoint(out)
    assert update == 2 and state["state"]["ring"]["obs"].shape == (2, 8, 13, 4, 36)
    assert state["state"]["ring"]["obs"].dtype == np.float32

    make_trainer(qmix_tiny(), tmp_path / "b").run()
    for run in ("run-000", "run-001"):
        assert (out / run / "metrics.jsonl").read_bytes() == (tmp_path / "b" / run / "metrics.jsonl").read_bytes()
    wb = load_checkpoint(tmp_path / "b")[1]["state"]["params"]["mixer"]["w1"]["layers"]["0"]["w"]
    wa = state["state"]["params"]["mixer"]["w1"]["layers"]["0"]["w"]
    assert np.array_equal(wa, wb) and not np.array_equal(wa[0], wa[1])        # runs differ by seed


@pytest.mark.slow      # 22 s; the host QMIX's determinism and outputs are guarded by the test above, its resume by
def test_qmix_on_football_resumes_with_a_half_precision_ring(tmp_path):   # test_qmix's resumable populations
    cfg = qmix_tiny("algo.buffer_dtype=float16")
    out = tmp_path / "q"
    make_trainer(cfg, out).run()
    ref = {run: read_jsonl(out / run / "metrics.jsonl") for run in ("run-000", "run-001")}
    _, state = load_checkpoint(out)
    assert state["state"]["ring"]["obs"].dtype == np.float16 and state["state"]["ring"]["state"].dtype == np.float16
    # as if killed after the first checkpoint
    (out / "checkpoints" / "update-000000002.npz").unlink()
    (out / "summary.json").unlink()
    resumed = make_trainer(load_config(out / "config.yaml"), out, resume=True, progress="off")
    summary = resumed.run()
    assert summary.steps_per_run == 64 and load_checkpoint(out)[0] == 2
    for run, ref_rows in ref.items():
        rows = read_jsonl(out / run / "metrics.jsonl")
        assert [r["step"] for r in rows] == [0, 32, 64]
        assert rows[:2] == ref_rows[:2]
    # the ring kept the checkpoint's 2 episodes per run; the second update added 2 more
    assert np.asarray(resumed.final_states.ring_count).tolist() == [4, 4]


def test_the_host_loop_makes_the_compiled_loops_medoe_update(tmp_path):
    """One MEDoE update (behaviour prior, DoE-modulated T, alpha and kappa, importance weights, experience
    buffer) through the host-stepped loop's collector (``PPO.host_collector``: its acting and its compiled
    update) equals the algorithm's own ``learn`` -- what the JAX-native loop's ``train_step`` runs after its
    rollout -- on the same window and keys."""
    import jax
    import jax.numpy as jnp
    from medoe.algos.medoe import FineTuneStart
    from medoe.algos.protocol import HostStep
    from medoe.algos.rollout import Transition, split_step_key
    from medoe.core.nets import Net, NetConfig
    from medoe.train.config import RunSpec

    cfg = tiny("algo.experience.size=64")
    medoe = {"temp_boost": 4.0, "ent_boost": 36.0, "kl_boost": 36.0, "kl_coef": 0.005}
    runs = [RunSpec(i, f"run-{i:03d}", i, medoe) for i in range(2)]
    probe = HostTrainer(cfg, tmp_path / "probe")
    params = jax_tree_numpy(probe.fresh_states.params)
    doe_net = Net(NetConfig(kind="mlp", hidden=[16]), probe.env.obs_dim, 1)
    doe = jax.vmap(jax.vmap(doe_net.init))(jax.random.split(jax.random.PRNGKey(3), 4).reshape(2, 2, 2))
    start = FineTuneStart(params, params["actor"], {"mlp": jax_tree_numpy(doe)}, "mlp", (16,))
    trainer = HostTrainer(cfg, tmp_path / "h", runs=runs, start=start, keep_experience=True)
    collector = trainer.stepper.collector
    algo, states, hp = trainer.algo, trainer.fresh_states, trainer.stepper.place(trainer.tables.hyper)
    P, E, T, n, D = 2, cfg.algo.n_envs, cfg.algo.n_steps, 2, trainer.env.obs_dim
    assert not collector.reads_state and not collector.reads_final          # IPPO, no bootstrapping
    rng = np.random.default_rng(0)
    obs = [jnp.asarray(rng.normal(size=(P, E, n, D)), jnp.float32) for _ in range(T + 1)]
    done = rng.random((T, P, E)) < 0.2
    flags = np.stack([rng.choice([-1.0, 0.0, 1.0], size=(T, P, E)), done, done & (rng.random((T, P, E)) < 0.5)])
    flags = jnp.asarray(flags, jnp.float32)
    window = collector.begin(states)
    actions = []
    for t in range(T):
        actions.append(collector.act(states, hp, window, obs[t], t))
        collector.observe(window, HostStep(obs[t], None, actions[t], flags[:, t], None, None))
    logps = list(window.logp)                    # what acting recorded: the actions' log-probabilities
    host_states, host_stats = collector.learn(jax.tree_util.tree_map(jnp.copy, states), hp, window, obs[T], None)

    def compiled_loop(state, h, window_obs, action, logp, f, last_obs):
        """What PPO.train_step does after its rollout, on the same window."""
        keys = split_step_key(state.key)
        next_key, k_update = keys.next, keys.update
        reward = jnp.broadcast_to(f[0][..., None], action.shape)
        traj = Transition(algo.actor.prepare(window_obs), algo.critic_input(window_obs, None), action, logp, reward,
                          f[1] > 0.5, f[2] > 0.5, None)
        episodes = state.episodes.cleared()
        for t in range(T):
            episodes = episodes.record(reward[t], traj.done[t])
        return algo.learn(state._replace(episodes=episodes), traj, last_obs, None, h, next_key, k_update)
    stack = lambda xs: jnp.stack(xs, axis=1)
    ref_states, ref_stats = jax.jit(jax.vmap(compiled_loop))(
        states, hp, stack(obs[:T]), stack(actions), stack(logps), jnp.moveaxis(flags, 2, 0), obs[T])
    assert float(np.asarray(ref_stats["imp_weight_min"]).min()) < 0.999      # the weights are not all 1
    for a, b in zip(jax.tree_util.tree_leaves(host_states), jax.tree_util.tree_leaves(ref_states)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)
    for k in ref_stats:
        np.testing.assert_allclose(np.asarray(host_stats[k]), np.asarray(ref_stats[k]), rtol=1e-5, atol=1e-6)
