"""The population runner: determinism, population independence, sweeps, kill-and-resume."""

import sys
from pathlib import Path
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import kill_at_first_file
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from medoe.io import read_jsonl
from medoe.config import ConfigError
from medoe.runner import Trainer, load_checkpoint, load_config, map_runs, resolve_batching

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["total_steps=3200", "eval.period=1600", "eval.episodes=10", "checkpoint.period=1600",
         "log.progress=off"]


def small(*overrides, config="configs/chainball/ippo.yaml"):
    return load_config(ROOT / config, [*SMALL, *overrides])


def train(tmp_path, name, *overrides, config="configs/chainball/ippo.yaml"):
    out = tmp_path / name
    trainer = Trainer(small(*overrides, config=config), out)
    # no library calls (LAPACK and the like) inside the programs: on the CPU they share the intra-op thread
    # pool and can deadlock when the population is split across host devices
    assert all("custom-call" not in program.as_text() for program in trainer._programs)
    return out, trainer.run()


def params_of(out, index):
    _, state = load_checkpoint(out)
    actor = state["state"]["params"]["actor"]
    critic = state["state"]["params"]["critic"]
    return {k: v[index] for k, v in {**{"a" + k: v for k, v in _flat(actor).items()},
                                     **{"c" + k: v for k, v in _flat(critic).items()}}.items()}


def _flat(tree, prefix=""):
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}/{k}"))
        else:
            out[f"{prefix}/{k}"] = v
    return out


def test_outputs_and_metrics(tmp_path):
    out, summary = train(tmp_path, "a", "seeds=3")
    assert (out / "config.yaml").is_file() and (out / "population.json").is_file()
    assert (out / "summary.json").is_file()
    rows = read_jsonl(out / "run-002" / "metrics.jsonl")
    assert [r["step"] for r in rows] == [0, 1600, 3200]
    assert "eval/normalised_return" in rows[0] and "train/actor_loss" in rows[1]
    assert 0.0 <= rows[-1]["eval/normalised_return"] <= 1.0
    assert summary["runs"] == 3 and len(summary["per_run"]) == 3
    assert list((out / "tensorboard").iterdir())
    saved = load_config(out / "config.yaml")
    assert saved == small("seeds=3")


def test_same_config_and_seed_give_identical_metrics(tmp_path):
    a, _ = train(tmp_path, "a", "seeds=2")
    b, _ = train(tmp_path, "b", "seeds=2")
    for run in ("run-000", "run-001"):
        assert (a / run / "metrics.jsonl").read_bytes() == (b / run / "metrics.jsonl").read_bytes()
    ra, rb = params_of(a, 1), params_of(b, 1)
    assert all(np.array_equal(ra[k], rb[k]) for k in ra)
    c, _ = train(tmp_path, "c", "seeds=2", "seed=5")
    assert (a / "run-000" / "metrics.jsonl").read_bytes() != (c / "run-000" / "metrics.jsonl").read_bytes()


@pytest.mark.parametrize("config,extra", [
    ("configs/chainball/ippo.yaml", []),
    ("configs/overcooked/ippo.yaml", ["total_steps=1024", "eval.period=512", "checkpoint.period=512"]),  # loop
    pytest.param("configs/chainball/mappo.yaml", ["algo.actor.kind=mlp", "algo.critic.kind=mlp",
                                                  "algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]"],
                 marks=pytest.mark.slow)])   # the MLP variant compiles for a minute; -m slow runs it
def test_a_run_does_not_depend_on_its_population(tmp_path, config, extra):
    alone, _ = train(tmp_path, "alone", "seed=3", "seeds=1", *extra, config=config)
    crowd, _ = train(tmp_path, "crowd", "seed=0", "seeds=5", *extra, config=config)   # 5 runs, padded to 6
    assert (alone / "run-000" / "metrics.jsonl").read_bytes() == (crowd / "run-003" / "metrics.jsonl").read_bytes()
    pa, pc = params_of(alone, 0), params_of(crowd, 3)
    assert all(np.array_equal(pa[k], pc[k]) for k in pa)


def test_map_runs_loop_computes_every_real_run_alone_and_leaves_padding_untouched():
    mesh = Mesh(np.array(jax.devices()[:2]), ("pop",))
    n_dev = mesh.devices.size

    def one(x, w, scale):
        return {"y": jnp.tanh(x @ w) * scale}
    x = jnp.arange(4 * 3 * 5, dtype=jnp.float32).reshape(4, 3, 5) / 50
    w = jnp.ones((4, 5, 2)) / 7
    sharding = NamedSharding(mesh, PartitionSpec("pop"))
    x, w = jax.device_put(x, sharding), jax.device_put(w, sharding)
    every = jax.device_put(np.full(n_dev, 4 // n_dev, np.int32), sharding)
    batched = jax.jit(map_runs(one, "vmap", mesh, (0, 0, None)))(x, w, 2.0, every)
    looped = jax.jit(map_runs(one, "loop", mesh, (0, 0, None)))(x, w, 2.0, every)
    np.testing.assert_allclose(looped["y"], batched["y"], rtol=1e-6)
    alone = jax.jit(lambda a, b: one(a, b, 2.0))(x[1], w[1])["y"]
    assert np.array_equal(looped["y"][1], alone)         # a run computed as if it were the only one
    fewer = jax.device_put(np.array([4 // n_dev] * (n_dev - 1) + [4 // n_dev - 1], np.int32), sharding)
    skipped = jax.jit(map_runs(one, "loop", mesh, (0, 0, None)))(x, w, 2.0, fewer)
    assert np.array_equal(skipped["y"][:3], looped["y"][:3]) and not np.any(skipped["y"][3])   # padding: zeros


def test_batching_is_validated_and_auto_picks_loop_for_networks_on_a_cpu():
    with pytest.raises(ConfigError, match="batching"):
        small("batching=scan")
    cfg = small("algo.actor.kind=mlp")
    assert resolve_batching(cfg, SimpleNamespace(matmul_free=False), "cpu") == "loop"
    assert resolve_batching(cfg, SimpleNamespace(matmul_free=True), "cpu") == "vmap"
    assert resolve_batching(cfg, SimpleNamespace(matmul_free=False), "gpu") == "vmap"
    assert resolve_batching(small("batching=vmap"), SimpleNamespace(matmul_free=False), "cpu") == "vmap"


def test_sweep_gives_each_run_its_hyperparameters(tmp_path):
    out, summary = train(tmp_path, "sweep", "seeds=2", "sweep={algo.lr_actor: [0.01, 0.05]}")
    assert [r["hyper"] for r in summary["per_run"]] == [{"lr_actor": 0.01}] * 2 + [{"lr_actor": 0.05}] * 2
    assert [r["seed"] for r in summary["per_run"]] == [0, 1, 0, 1]
    single, _ = train(tmp_path, "single", "seeds=1", "seed=1", "algo.lr_actor=0.05")
    assert (out / "run-003" / "metrics.jsonl").read_bytes() == (single / "run-000" / "metrics.jsonl").read_bytes()


def _metrics(out, n):
    return [(out / f"run-{i:03d}" / "metrics.jsonl").read_bytes() for i in range(n)]


def test_killed_run_resumes_to_the_same_result(tmp_path):
    overrides = ["seeds=2", "total_steps=96000", "eval.period=8000", "eval.episodes=10", "checkpoint.period=8000",
                 "log.progress=lines"]
    ref = tmp_path / "ref"
    Trainer(load_config(ROOT / "configs/chainball/ippo.yaml", [*overrides, "log.progress=off"]), ref).run()

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "medoe.cli", "train", str(ROOT / "configs/chainball/ippo.yaml"), *overrides,
           "--out", str(out)]
    kill_at_first_file(cmd, out, "checkpoints/update-*.npz", timeout=240)
    done_at_kill = sorted((out / "checkpoints").glob("update-*.npz"))
    assert done_at_kill, "no checkpoint was written before the kill"
    assert not (out / "summary.json").exists(), "the run finished before it could be killed"

    cfg = load_config(out / "config.yaml")
    Trainer(cfg, out, resume=True, progress="off").run()
    assert _metrics(out, 2) == _metrics(ref, 2)
    for i in range(2):
        a, b = params_of(out, i), params_of(ref, i)
        assert all(np.array_equal(a[k], b[k]) for k in a)
    _, state_a = load_checkpoint(out)
    _, state_b = load_checkpoint(ref)
    fa, fb = _flat(state_a["state"]), _flat(state_b["state"])
    assert all(np.array_equal(fa[k], fb[k]) for k in fa)      # keys, optimiser and environments too


def test_resume_of_a_finished_run_changes_nothing(tmp_path):
    out, _ = train(tmp_path, "done")
    before = _metrics(out, 1)
    Trainer(load_config(out / "config.yaml"), out, resume=True, progress="off").run()
    assert _metrics(out, 1) == before


def test_resume_refuses_a_different_config(tmp_path):
    out, _ = train(tmp_path, "x")
    from medoe.config import ConfigError
    with pytest.raises(ConfigError, match="differs"):
        Trainer(small("algo.lr_actor=0.5"), out, resume=True).run()


def test_greedy_evaluation_and_a_missing_gpu(tmp_path):
    import jax
    from medoe.config import ConfigError
    _, summary = train(tmp_path, "greedy", "eval.greedy=true", "eval.temperature=0.5")
    assert 0.0 <= summary["final"]["mean"] <= 1.2
    try:
        jax.devices("gpu")
    except RuntimeError:
        with pytest.raises(ConfigError, match="device: got 'gpu' but JAX finds no GPU"):
            Trainer(small("device=gpu"), tmp_path / "gpu")
