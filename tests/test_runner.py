"""The population runner: determinism, population independence, sweeps, kill-and-resume."""

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import kill_at_first_file, on_the_products_emitters, signal_at_first_file
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from medoe.cli import main
from medoe.core.io import FolderBusy, read_jsonl, read_tree
from medoe.core.config import ConfigError
from medoe.train.trainers import Trainer
from medoe.train.checkpoints import load_checkpoint
from medoe.train.config import load_config
from medoe.train.devices import map_runs, resolve_batching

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
    assert all("custom-call" not in program.as_text() for program in trainer.stepper.programs)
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
    assert summary.runs == 3 and len(summary.per_run) == 3
    assert list((out / "tensorboard").iterdir())
    saved = load_config(out / "config.yaml")
    assert saved == small("seeds=3")
    # the host takes the device's results once per chunk, never per update: chunks end at evaluations and
    # checkpoints (every 50 of the 100 updates) and at snapshots (50 in the config: every 2 updates)
    loop = summary.timing["loop"]
    assert (loop["chunks"], loop["evaluations"], loop["checkpoints"], loop["snapshots"]) == (50, 2, 2, 50)
    _, fewer = train(tmp_path, "b", "seeds=3", "checkpoint.snapshots=0")
    assert fewer.timing["loop"]["chunks"] == 2
    assert all(loop[k] >= 0 for k in ("chunks_s", "evaluation_s", "checkpoint_s", "host_s"))


@pytest.mark.product_xla
def test_same_config_and_seed_give_identical_metrics(tmp_path):
    """Built from nothing or with the programs an earlier trainer of the same population compiled in this
    process (``steppers.programs``: the seed is an argument of them, not part of them), a run is the same."""
    from medoe.train.steppers import programs
    programs.clear()
    a, _ = train(tmp_path, "a", "seeds=2")
    kept, _ = train(tmp_path, "kept", "seeds=2", "seed=5", "log.tensorboard=false")  # a's programs
    programs.clear()
    b, _ = train(tmp_path, "b", "seeds=2", "seed=5")                                  # compiled again
    for run in ("run-000", "run-001"):
        assert (kept / run / "metrics.jsonl").read_bytes() == (b / run / "metrics.jsonl").read_bytes()
    ra, rb = params_of(kept, 1), params_of(b, 1)
    assert all(np.array_equal(ra[k], rb[k]) for k in ra)
    assert (a / "run-000" / "metrics.jsonl").read_bytes() != (b / "run-000" / "metrics.jsonl").read_bytes()


def test_programs_are_kept_by_what_reaches_them():
    """The key of a population's kept programs ignores where results go, when they are written, the seed and
    (when the learning rate is not annealed) the run's length, and tells apart whatever else differs."""
    from medoe.train.config import population
    from medoe.train.loop import algo_config, population_tables
    from medoe.train.steppers import programs
    from medoe.train.steppers.compiled import CompiledStepper

    def key(*overrides, env=None):
        cfg = small("seeds=2", *overrides)
        stepper = CompiledStepper(cfg, population(cfg), None, algo_config(cfg, False), env)
        tables = population_tables(stepper.algo, population(cfg), None)
        return programs.program_key(stepper, tables, (stepper.batching, stepper.block))
    base = key()
    import copy
    from medoe.envs.build import build_env
    env = build_env(small())
    reloaded = copy.copy(env)                  # its class defined again (a module reloaded in a notebook)
    reloaded.__class__ = type(type(env).__name__, (type(env),), {})
    assert key(env=env) == base and key(env=reloaded) != base
    assert key("seed=9", "name=other", "out_dir=elsewhere", "log.progress=lines", "checkpoint.period=800",
               "eval.period=800", "eval.at_start=false", "total_steps=99999") == base
    for other in ("seeds=3", "eval.episodes=3", "eval.greedy=true", "algo.n_epochs=2", "env.max_steps=40",
                  "algo.lr_actor=0.05"):
        assert key(other) != base, other
    assert key("algo.anneal_lr=linear") != key("algo.anneal_lr=linear", "total_steps=99999")


def test_kept_programs_take_each_populations_own_start(tmp_path):
    """A fine-tuning population of the same config and shapes as an earlier one reuses its programs, and
    starts from its own start trees, not the earlier one's: they are arguments of the programs."""
    from medoe.algos.medoe import FineTuneStart
    cfg = small("seeds=2")
    fresh = jax.tree_util.tree_map(np.asarray, Trainer(cfg, tmp_path / "fresh").fresh_states.params)
    params = [fresh, jax.tree_util.tree_map(lambda x: x + np.float32(0.5), fresh)]
    first, second = (Trainer(cfg, tmp_path / f"ft{i}", start=FineTuneStart(p)) for i, p in enumerate(params))
    assert second.stepper.programs[0] is first.stepper.programs[0]           # the same compiled chunk
    for trainer, p in ((first, params[0]), (second, params[1])):
        for a, b in zip(jax.tree_util.tree_leaves(trainer.fresh_states.params), jax.tree_util.tree_leaves(p)):
            np.testing.assert_array_equal(np.asarray(a), b)


@pytest.mark.parametrize("config,extra", [
    ("configs/chainball/ippo.yaml", []),
    pytest.param("configs/overcooked/ippo.yaml", ["total_steps=1024", "eval.period=512", "checkpoint.period=512"],
                 marks=pytest.mark.slow),  # loop (each run computed alone); slow, 40 s: blocks are the risk, guarded above and below
    pytest.param("configs/football/attack.yaml",       # the jax backend: the fork's AI compiles for a minute
                 ["total_steps=1024", "eval.period=512", "checkpoint.period=512", "algo.n_envs=8", "algo.n_steps=16",
                  "algo.actor.hidden=[16]", "algo.critic.hidden=[16]", "algo.n_epochs=2", "env.max_steps=64"],
                 marks=pytest.mark.slow),
    pytest.param("configs/chainball/mappo.yaml", ["algo.actor.kind=mlp", "algo.critic.kind=mlp",
                                                  "algo.actor.hidden=[64, 64]", "algo.critic.hidden=[64, 64]"],
                 marks=pytest.mark.slow)])   # the MLP variant compiles for a minute; -m slow runs it
@pytest.mark.product_xla
@on_the_products_emitters
def test_a_run_does_not_depend_on_its_population(tmp_path, config, extra):
    # 5 runs on 2 cores, padded to 6 (3 per core); run 2 is the last slot of the first core
    alone, _ = train(tmp_path, "alone", "seed=2", "seeds=1", *extra, config=config)
    crowd, _ = train(tmp_path, "crowd", "seed=0", "seeds=5", *extra, config=config)
    assert (alone / "run-000" / "metrics.jsonl").read_bytes() == (crowd / "run-002" / "metrics.jsonl").read_bytes()
    pa, pc = params_of(alone, 0), params_of(crowd, 2)
    assert all(np.array_equal(pa[k], pc[k]) for k in pa)


@pytest.mark.product_xla
@on_the_products_emitters
def test_a_tabular_run_does_not_depend_on_its_block_or_its_place_in_it(tmp_path):
    # blocks of 8 (the tables' default): alone, the run is first in a block of padding copies; in 20 runs
    # (2 devices x 2 blocks of 8) run 12 is the 5th of the second block of the first device
    alone, _ = train(tmp_path, "alone", "seed=12", "seeds=1")
    crowd, summary = train(tmp_path, "crowd", "seed=0", "seeds=20")
    assert summary.machine["batching"] == "blocks" and summary.machine["block"] == 8
    assert (alone / "run-000" / "metrics.jsonl").read_bytes() == (crowd / "run-012" / "metrics.jsonl").read_bytes()
    pa, pc = params_of(alone, 0), params_of(crowd, 12)
    assert all(np.array_equal(pa[k], pc[k]) for k in pa)


@pytest.mark.product_xla
@on_the_products_emitters
def test_map_runs_blocks_compute_a_run_alike_at_every_place_of_a_block():
    # odd sizes, reductions, transcendentals: a run's numbers must not depend on which lane of its block it
    # fills, nor on which block it is in, nor on the other runs of its block
    mesh = Mesh(np.array(jax.devices()[:1]), ("pop",))

    def one(x, w):
        h = jnp.tanh(x @ w)
        logp = jax.nn.log_softmax(h * 3.0, axis=-1)
        return {"y": logp, "s": jnp.sum(jnp.exp(logp) * h) + jnp.log1p(jnp.mean(x ** 2))}
    rng = np.random.default_rng(0)
    x = rng.normal(size=(12, 7, 5)).astype(np.float32)
    w = rng.normal(size=(12, 5, 3)).astype(np.float32)
    n = jnp.array([12], np.int32)
    blocks = jax.jit(map_runs(one, "blocks", mesh, (0, 0), block=4))
    every = blocks(x, w, n)
    for place in range(4):
        for i in range(12):           # run i moved to each lane of the first block, among other runs
            order = np.roll(np.arange(12), place - i)
            moved = blocks(x[order], w[order], n)
            assert all(np.array_equal(moved[k][place], every[k][i]) for k in every)
    skipped = blocks(x, w, jnp.array([5], np.int32))      # 5 real runs: two blocks; the third is untouched
    assert all(np.array_equal(skipped[k][:8], every[k][:8]) for k in every)
    assert not np.any(skipped["y"][8:])


@pytest.mark.product_xla
@on_the_products_emitters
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


def test_batching_is_validated_and_auto_picks_loop_for_networks_and_blocks_for_tables_on_a_cpu():
    with pytest.raises(ConfigError, match="batching"):
        small("batching=scan")
    cfg = small("algo.actor.kind=mlp")
    assert resolve_batching(cfg, SimpleNamespace(matmul_free=False), "cpu") == "loop"
    assert resolve_batching(cfg, SimpleNamespace(matmul_free=True), "cpu") == "blocks"
    assert resolve_batching(cfg, SimpleNamespace(matmul_free=False), "gpu") == "vmap"
    assert resolve_batching(small("batching=vmap"), SimpleNamespace(matmul_free=False), "cpu") == "vmap"


def test_sweep_gives_each_run_its_hyperparameters(tmp_path, capsys):
    out, summary = train(tmp_path, "sweep", "seeds=2", "sweep={algo.lr_actor: [0.01, 0.05]}", "log.progress=lines")
    assert [r.hyper for r in summary.per_run] == [{"lr_actor": 0.01}] * 2 + [{"lr_actor": 0.05}] * 2
    assert [r.seed for r in summary.per_run] == [0, 1, 0, 1]
    import json
    from medoe.core.stats import mean_ci95
    finals = summary.values("eval/normalised_return")
    points = summary.per_point                      # a row per sweep point; "final" still pools them
    assert [(p["hyper"], p["runs"], p["names"], p["seeds"]) for p in points] == [
        ({"lr_actor": 0.01}, 2, ["run-000", "run-001"], [0, 1]),
        ({"lr_actor": 0.05}, 2, ["run-002", "run-003"], [0, 1])]
    for p, vals in zip(points, (finals[:2], finals[2:])):
        m, ci = mean_ci95(vals)
        assert p["mean"] == pytest.approx(float(m)) and p["ci95"] == pytest.approx(float(ci))
    assert summary.final.mean == pytest.approx(float(np.mean(finals)))
    assert json.loads((out / "summary.json").read_text())["per_point"] == points
    last = capsys.readouterr().err.strip().splitlines()[-1]          # the console's line: a row per point
    assert last.endswith(f"normalised return lr_actor=0.01: {points[0]['mean']:.3f} ± {points[0]['ci95']:.3f}; "
                         f"lr_actor=0.05: {points[1]['mean']:.3f} ± {points[1]['ci95']:.3f}"), last
    single, _ = train(tmp_path, "single", "seeds=1", "seed=1", "algo.lr_actor=0.05")
    assert (out / "run-003" / "metrics.jsonl").read_bytes() == (single / "run-000" / "metrics.jsonl").read_bytes()


def _metrics(out, n):
    return [(out / f"run-{i:03d}" / "metrics.jsonl").read_bytes() for i in range(n)]


@pytest.mark.product_xla
def test_killed_run_resumes_to_the_same_result(tmp_path):
    overrides = ["seeds=2", "total_steps=48000", "eval.period=8000", "eval.episodes=10", "checkpoint.period=8000",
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


@pytest.mark.slow      # 15 s; the stop-within-the-grace test below sends SIGTERM to `medoe train` too and checks
def test_sigterm_saves_a_checkpoint_and_resume_ends_where_an_uninterrupted_run_does(tmp_path):  # the same (and more)
    # what SLURM and Kubernetes send before a kill: treated as Ctrl-C (a checkpoint after the current piece, exit 143)
    overrides = ["seeds=2", "total_steps=32000", "eval.period=8000", "eval.episodes=10", "checkpoint.period=8000",
                 "log.tensorboard=false"]
    out, log = tmp_path / "term", tmp_path / "term.log"
    cmd = [sys.executable, "-m", "medoe.cli", "train", str(ROOT / "configs/chainball/ippo.yaml"), *overrides,
           "log.progress=lines", "--out", str(out)]
    code = signal_at_first_file(cmd, out, "checkpoints/update-*.npz", signal.SIGTERM, log, timeout=240)
    text = log.read_text()
    stopped = re.search(r"interrupted: checkpoint saved at update ([\d,]+)", text)
    assert code == 143 and stopped and "SIGTERM: stopping after the current piece of work" in text, text
    update = int(stopped.group(1).replace(",", ""))
    assert (out / "checkpoints" / f"update-{update:09d}.npz").is_file()       # the stop point's checkpoint
    assert not (out / "summary.json").exists() and not (out / ".lock").exists()

    ref = tmp_path / "ref"
    Trainer(load_config(ROOT / "configs/chainball/ippo.yaml", [*overrides, "log.progress=off"]), ref).run()
    assert main(["train", "--resume", str(out), "--progress", "off"]) == 0
    assert _metrics(out, 2) == _metrics(ref, 2)


def _lock_of(pid: int) -> str:
    """A run folder's lock as another medoe process on this host writes it."""
    return json.dumps({"host": socket.gethostname(), "pid": pid, "started": time.time(), "what": "run folder",
                       "token": "theirs"})


HOLD = """
import sys, time
from pathlib import Path
from medoe.core.io import folder_lock
with folder_lock(sys.argv[1], "run folder"):
    Path(sys.argv[2]).write_text("held")
    time.sleep(120)
"""


def _hold(folder: Path, tmp_path: Path) -> subprocess.Popen:
    """Another process holding ``folder``'s lock (returns once it holds it)."""
    flag = tmp_path / f"held-{folder.name}"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), str(flag)])
    deadline = time.time() + 60
    while not flag.exists() and time.time() < deadline:
        time.sleep(0.02)
    assert flag.exists()
    return holder


def test_a_second_writer_of_a_run_folder_is_refused_naming_the_holder_before_compiling(tmp_path, capsys):
    out = tmp_path / "busy"
    holder = _hold(out, tmp_path)                                   # a live process of this host holds the folder
    try:
        line = (f"run folder {out} is in use by another medoe process (host {socket.gethostname()}, pid "
                f"{holder.pid}, since ")
        assert main(["train", str(ROOT / "configs/chainball/ippo.yaml"), *SMALL, "--out", str(out)]) == 2
        errors = [e for e in capsys.readouterr().err.splitlines() if e.startswith("medoe:")]
        assert len(errors) == 1 and errors[0].startswith(f"medoe: error: {line}") and str(out / ".lock") in errors[0]
        from medoe.train import loop

        def compiles(*args, **kwargs):
            raise AssertionError("the trainer set up (and compiled) before refusing")
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(loop.PopulationTrainer, "_set_up", compiles)
            with pytest.raises(FolderBusy, match=re.escape(line)):
                Trainer(small(), out, resume=True)                  # refused before compiling
        assert sorted(p.name for p in out.iterdir()) == [".lock", ".lock.fence"]   # nothing written, its lock kept
        holder.kill()                                                # kill -9: the kernel frees the lock at once
        holder.wait()
        summary = Trainer(small("seeds=1"), out).run()
        assert summary.runs == 1 and not (out / ".lock").exists()
    finally:
        holder.kill()
        holder.wait()
    early = Trainer(small("seeds=1"), tmp_path / "early")           # a trainer holds its folder from set-up on
    with pytest.raises(FolderBusy, match="is in use by another medoe process"):
        Trainer(small("seeds=1"), tmp_path / "early")
    assert early.run().runs == 1


def test_a_lock_left_by_a_dead_process_on_this_host_is_taken_over(tmp_path, capsys):
    out = tmp_path / "stale"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])      # killed -9 while it held the folder, say
    dead.wait()
    (out / ".lock").write_text(_lock_of(dead.pid))
    summary = Trainer(small("seeds=1"), out).run()
    assert summary.runs == 1 and (out / "summary.json").is_file()
    assert (f"medoe: run folder {out}: taking over the lock left by pid {dead.pid} on {socket.gethostname()} "
            f"(that process is gone)") in capsys.readouterr().err
    assert not (out / ".lock").exists()                            # released when the run ended


def test_resume_of_a_finished_run_changes_nothing(tmp_path):
    out, _ = train(tmp_path, "done")
    before, timing = _metrics(out, 1), json.loads((out / "summary.json").read_text())["timing"]
    Trainer(load_config(out / "config.yaml"), out, resume=True, progress="off").run()
    assert _metrics(out, 1) == before
    assert json.loads((out / "summary.json").read_text())["timing"] == timing     # the training's, not the re-read's


def test_a_run_folder_written_before_blocks_resumes(tmp_path):
    # as a257715 wrote it: no block_size in config.yaml or the checkpoints' config hash, 5 runs padded to 6
    from medoe.core.config import config_hash
    from medoe.core.io import save_pytree
    from medoe.train.config import run_identity
    out, _ = train(tmp_path, "old", "seeds=5", "total_steps=640", "eval.period=320", "checkpoint.period=320")
    full = _metrics(out, 5)
    cfg = load_config(out / "config.yaml")
    old_yaml = "".join(line for line in (out / "config.yaml").read_text().splitlines(True)
                       if not line.startswith("block_size:"))
    (out / "config.yaml").write_text(old_yaml)
    last = max((out / "checkpoints").glob("update-*.npz"))
    last.unlink()
    (out / "summary.json").unlink()
    first = max((out / "checkpoints").glob("update-*.npz"))
    tree, meta = read_tree(first)
    six = jax.tree_util.tree_map(lambda x: np.concatenate([x[:5], x[4:5]]) if np.ndim(x) else x, tree)
    save_pytree(first, six, {**meta, "config_hash": config_hash(run_identity(cfg, 1))})
    Trainer(load_config(out / "config.yaml"), out, resume=True, progress="off").run()
    assert _metrics(out, 5) == full


def _npz_quoting_its_bytes(path):
    """A damaged checkpoint whose member's header length field is off: numpy then quotes ~9 KB of raw bytes."""
    import io
    buf = io.BytesIO()
    np.savez(buf, big=np.zeros(100_000, np.float32))
    data = bytearray(buf.getvalue())
    i = data.find(b"\x93NUMPY")
    data[i + 8:i + 10] = (9000).to_bytes(2, "little")
    path.write_bytes(bytes(data))


def test_unreadable_checkpoints_are_named_in_one_short_line_each(tmp_path, capsys):
    out, _ = train(tmp_path, "x", "total_steps=640", "eval.period=320", "checkpoint.period=320")
    first, last = sorted((out / "checkpoints").glob("update-*.npz"))
    _npz_quoting_its_bytes(last)
    first.write_bytes(first.read_bytes()[:100])                  # torn
    capsys.readouterr()
    Trainer(load_config(out / "config.yaml"), out, resume=True, progress="lines").run()
    captured = capsys.readouterr()
    lines = (captured.out + captured.err).splitlines()
    skipped = [ln for ln in captured.err.splitlines() if ln.startswith("skipping unreadable checkpoint")]
    assert len(skipped) == 2 and all(len(ln) < 400 for ln in skipped), skipped
    # numpy's own words for a damaged header change between versions (2.4: "ValueError: Cannot parse header",
    # 2.5: "TokenError: ..."): the line names the file and the exception's type, whatever they are
    assert last.name in skipped[0] and re.search(r": [A-Za-z]*Error: ", skipped[0]), skipped[0]
    assert first.name in skipped[1] and "BadZipFile" in skipped[1]
    said = [ln for ln in lines if ln.startswith("resume:")]
    assert said == [f"resume: none of {out}'s 2 checkpoint(s) is readable ({last.name}, {first.name}); "
                    f"starting from step 0"]
    assert (out / "summary.json").is_file()
    # set aside, not deleted, and out of pruning's way: the new run's own checkpoints are the ones kept
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == sorted([
        "update-000000010.npz", "update-000000020.npz", f"{first.name}.unreadable", f"{last.name}.unreadable"])


def test_resume_with_total_steps_alone_extends_the_run_and_a_refused_one_writes_nothing(tmp_path):
    out, _ = train(tmp_path, "x")                                           # 3,200 steps
    ref, _ = train(tmp_path, "ref", "total_steps=6400")
    config = (out / "config.yaml").read_text()
    with pytest.raises(ConfigError, match="extended, not shortened"):
        Trainer(small("total_steps=1600"), out, resume=True).run()
    assert not (out / "extended.json").exists() and (out / "config.yaml").read_text() == config
    Trainer(small("total_steps=6400"), out, resume=True).run()
    assert json.loads((out / "extended.json").read_text()) == [3200]
    # the extension is the longer run, as if it had been asked at once: its parameters and evaluations (the
    # training statistics' means agree to float summation order, their chunks being cut at other updates)
    for i, run in enumerate(("run-000", "run-001")):
        evals = lambda folder: [{k: v for k, v in row.items() if k.startswith("eval/") or k == "step"}  # noqa: E731
                                for row in read_jsonl(folder / run / "metrics.jsonl")]
        assert evals(out) == evals(ref) and len(evals(out)) == 5
        mine, theirs = params_of(out, i), params_of(ref, i)
        assert mine.keys() == theirs.keys() and all(np.array_equal(mine[k], theirs[k]) for k in mine)
    Trainer(small("total_steps=6400"), out, resume=True).run()                # resumed again: no overrides


def test_resume_refuses_a_different_config(tmp_path):
    out, _ = train(tmp_path, "x")
    from medoe.core.config import ConfigError
    with pytest.raises(ConfigError, match=r"change algo.lr_actor \(0.02 -> 0.5\) from the run's .*config.yaml; "
                                          r"resume with no overrides \(or total_steps=N alone, to extend the run\)"):
        Trainer(small("algo.lr_actor=0.5"), out, resume=True).run()


def test_greedy_evaluation_and_a_missing_gpu(tmp_path):
    import jax
    from medoe.core.config import ConfigError
    _, summary = train(tmp_path, "greedy", "eval.greedy=true", "eval.temperature=0.5")
    assert 0.0 <= summary.final.mean <= 1.2
    try:
        jax.devices("gpu")
    except RuntimeError:
        with pytest.raises(ConfigError, match="device: got 'gpu' but JAX finds no GPU"):
            Trainer(small("device=gpu"), tmp_path / "gpu")


def test_background_writes_keep_their_order_and_raise_their_errors(tmp_path):
    from medoe.core.io import BackgroundWrites
    writes, seen = BackgroundWrites(), []
    for i in range(5):
        writes.submit(lambda i=i: (time.sleep(0.01), seen.append(i)))
    writes.wait()
    assert seen == [0, 1, 2, 3, 4]

    def fail():
        raise OSError("disk full")
    writes.submit(fail)
    with pytest.raises(OSError, match="disk full"):
        writes.wait()
    writes.submit(lambda: seen.append(5))          # usable again after an error
    writes.close()
    assert seen[-1] == 5


SLOW = ["env={id: 'byo_envs:slow_chainball', seconds: 0.05, episode_limit: 4}", "algo.actor.kind=mlp",
        "algo.critic.kind=mlp", "seeds=1", "total_steps=768", "eval.period=384", "eval.episodes=2",
        "eval.at_start=false", "checkpoint.period=384", "checkpoint.snapshots=0", "log.tensorboard=false"]


#: SLOW's chainball, counting its steps as they run: one byte per call of the step's host callback (under
#: ``jax.vmap``: one per step of all the environments), appended to the file ``$MEDOE_TEST_STEPS`` names
COUNTED = '''
import os
from byo_envs import SlowChainball


class CountedSlowChainball(SlowChainball):
    @property
    def seconds(self):                          # read by the callback each time a step runs
        if os.environ.get("MEDOE_TEST_STEPS"):
            with open(os.environ["MEDOE_TEST_STEPS"], "ab") as f:
                f.write(b".")
        return self._seconds

    @seconds.setter
    def seconds(self, value):
        self._seconds = value


def counted_slow_chainball(seconds=0.01, episode_limit=90):
    return CountedSlowChainball(seconds, episode_limit)
'''


def _wait_for(ready, proc: subprocess.Popen, log: Path, what: str, timeout: float = 240) -> None:
    """Poll ``ready()`` until it holds; fails the test, with the process's output, if ``proc`` ends first or
    ``timeout`` seconds pass (a deadline for a hung run, not a measurement)."""
    deadline = time.monotonic() + timeout
    while not ready():
        ended = proc.poll() is not None
        if ended or time.monotonic() > deadline:
            if not ended:
                proc.kill()
                proc.wait()
            why = f"the run ended, exit {proc.returncode}" if ended else f"{timeout:g} s passed; run killed"
            pytest.fail(f"{what}: not seen ({why}); its output:\n{log.read_text()}")
        time.sleep(0.005)


def test_sigterm_inside_a_long_chunk_stops_within_the_grace_and_resumes_byte_identically(tmp_path, monkeypatch):
    """A learner at ~0.2 s per update, chunks of 12 updates (2.4 s) and a 1.5 s grace: the chunk runs in pieces
    of at most ~0.75 s (the first one update, to measure it), SIGTERM once the second piece is running stops
    the run at that piece's end, mid-chunk, and the resume ends with the metrics and parameters of an
    uninterrupted run computed in one piece per chunk. No clock decides: the test waits on the env's own count
    of the steps it has run."""
    monkeypatch.syspath_prepend(str(ROOT / "tests"))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("MEDOE_TEST_STEPS", raising=False)
    (tmp_path / "counted_slow.py").write_text(COUNTED)
    slow = ["env={id: 'counted_slow:counted_slow_chainball', seconds: 0.05, episode_limit: 4}", *SLOW[1:]]
    ref = tmp_path / "ref"
    Trainer(load_config(ROOT / "configs/chainball/ippo.yaml", [*slow, "log.stop_grace=1000000", "log.progress=off"]),
            ref).run()
    out, log, steps = tmp_path / "stopped", tmp_path / "stopped.log", tmp_path / "steps"
    env = {**os.environ, "MEDOE_TEST_STEPS": str(steps),
           "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, "-m", "medoe.cli", "train", str(ROOT / "configs/chainball/ippo.yaml"), *slow,
           "--stop-grace", "1.5", "--progress", "lines", "--out", str(out)]
    per_update = 4                              # algo.n_steps: the steps of one update's rollout
    with open(log, "w") as sink:
        proc = subprocess.Popen(cmd, env=env, stdout=sink, stderr=subprocess.STDOUT, text=True)
        # the first update (the first piece) has run and the second piece is under way: the stop handler is in
        # place (training runs inside it) and the chunk's end is more than the grace away
        _wait_for(lambda: steps.exists() and steps.stat().st_size > per_update, proc, log,
                  "the run's second update")
        sent = time.perf_counter()
        at = steps.stat().st_size
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=120)
        took = time.perf_counter() - sent
    text = log.read_text()
    stopped = re.search(r"interrupted: checkpoint saved at update ([\d,]+)", text)
    assert code == 143 and stopped and "SIGTERM: stopping after the current piece of work" in text, text
    update = int(stopped.group(1).replace(",", ""))
    assert (out / "checkpoints" / f"update-{update:09d}.npz").is_file()       # the stop point's checkpoint
    assert not (out / "summary.json").exists() and not (out / ".lock").exists()
    print(f"SIGTERM after {at} steps; process ended {took:.2f} s after it (grace 1.5 s), at update {update} of "
          f"the first 12-update chunk")
    # mid-chunk, after the first piece: the stop came at the end of a piece of at most half the grace, not at
    # the chunk's end (update 12), where a chunk run in one piece would stop (the times are printed, not bounded)
    assert 1 < update < 12, (update, at, text)
    assert main(["train", "--resume", str(out), "--progress", "off"]) == 0
    assert _metrics(out, 1) == _metrics(ref, 1)
    _, a = load_checkpoint(out)
    _, b = load_checkpoint(ref)
    fa, fb = _flat(a["state"]), _flat(b["state"])
    assert all(np.array_equal(fa[k], fb[k]) for k in fa)


def test_lines_progress_never_goes_quiet_and_changes_no_number(tmp_path, monkeypatch, capsys):
    """In lines mode a line comes between chunk ends once Progress.quiet_s has passed (here 0 s: at every piece
    the device hands back), and the run's numbers are the same as with none."""
    from medoe.core.monitor import Progress
    overrides = ["seeds=1", "total_steps=6400", "eval.period=0", "checkpoint.period=0", "log.stop_grace=0.0001",
                 "log.progress=lines"]
    written = {}
    for quiet in (float("inf"), 0.0):
        monkeypatch.setattr(Progress, "quiet_s", quiet)
        out = tmp_path / f"quiet-{quiet}"
        Trainer(load_config(ROOT / "configs/chainball/ippo.yaml", overrides), out, progress="lines").run()
        lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("[step ")]
        written[quiet] = (len(lines), _metrics(out, 1))
    assert written[0.0][0] > written[float("inf")][0] + 2          # lines between the chunk ends
    assert written[0.0][1] == written[float("inf")][1]              # the same numbers
