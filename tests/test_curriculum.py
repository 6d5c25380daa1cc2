"""Zoo, DoE classifiers and curricula end to end, on tiny budgets."""

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import kill_at_first_file

from medoe import zoo as zoo_lib
from medoe.cli import main
from medoe.core.config import ConfigError
from medoe.curriculum import (ABLATION_CELLS, REFERENCE_SWITCHES, Curriculum, arm_hyper, arm_preset,
                              load_curriculum)
from medoe.train.checkpoints import load_checkpoint

ROOT = Path(__file__).resolve().parents[1]
CB = ROOT / "configs" / "chainball"
SOURCE = ["total_steps=4000", "eval.period=2000", "eval.episodes=10", "checkpoint.period=2000",
          "algo.experience.size=1000"]


def write_curriculum(folder: Path, **changes) -> Path:
    spec = {
        "name": "tiny", "zoo": str(folder / "zoo"), "out_dir": str(folder / "runs"),
        "agents": ["alice", "bob", "carol", "dave"],
        "sources": [{"name": "def", "task": str(CB / "def.yaml"), "team": ["alice", "bob"], "seeds": 2,
                     "overrides": SOURCE},
                    {"name": "att", "task": str(CB / "att.yaml"), "team": ["carol", "dave"], "seeds": 2,
                     "overrides": SOURCE}],
        "classifier": {"max_epochs": 4, "batch_size": 256},
        "finetune": {"task": str(CB / "finetune.yaml"), "arms": ["naive", "bp", "medoe"], "seeds": 1,
                     "overrides": ["total_steps=32000", "eval.period=8000", "eval.episodes=10",
                                   "checkpoint.period=8000", "checkpoint.snapshots=4"]},
        "baselines": [{"name": "ippo", "task": str(CB / "ippo.yaml"), "seeds": 2,
                       "overrides": ["total_steps=4000", "eval.period=2000", "eval.episodes=10"]}],
    }
    spec.update(changes)
    path = folder / "curriculum.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def run_curriculum(path: Path, log=None):
    cfg, base = load_curriculum(path)
    return Curriculum(cfg, base, progress="off", log=log or (lambda *_: None)).run()


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    folder = tmp_path_factory.mktemp("curriculum")
    path = write_curriculum(folder)
    return folder, path, run_curriculum(path)


def test_curriculum_runs_every_stage(done):
    folder, _, record = done
    ft = record.finetune
    assert ft.arms == ["naive", "bp", "medoe"] and len(ft.teams) == 4        # 2 x 2 pairings
    per_run = ft.summary.per_run
    assert len(per_run) == 12 and {r.arm for r in per_run} == {"naive", "bp", "medoe"}
    assert all(np.isfinite(r.value("eval/normalised_return")) for r in per_run)
    assert ft.offset_steps == record.source_steps == 8000                     # N_tot counts the sources
    assert record.baselines[0].summary.runs == 2
    kinds = sorted(t.manifest["kind"] for t in zoo_lib.list_teams(folder / "zoo"))
    assert kinds == ["doe"] * 4 + ["team"] * 4
    stage = json.loads((Path(ft.dir) / "stage.json").read_text())
    assert len(stage["classifiers"]) == 4
    warned = {(w["team"], w["validation_accuracy"]) for w in ft.classifier_warnings}   # equal sources: < 0.6
    assert warned == {(c["team"], a) for c in stage["classifiers"] for a in c["validation_accuracy"] if a < 0.6}
    assert ft.classifier_warnings == stage["classifier_warnings"]
    pop = json.loads((Path(ft.dir) / "population.json").read_text())
    medoe_hyper = [r["hyper"] for r in pop["runs"] if r["labels"]["arm"] == "medoe"][0]
    assert medoe_hyper["temp_boost"] == 4 and medoe_hyper["kl_boost"] == 36 and medoe_hyper["kl_coef"] == 0.005
    assert [r["hyper"]["kl_coef"] for r in pop["runs"] if r["labels"]["arm"] == "naive"] == [0.0] * 4


def test_equilibrium_analysis_of_a_curriculum(done, capsys):
    """`medoe analyse equilibrium` on a curriculum's results: every tabular population, per arm, with the
    evaluation temperature each arm is evaluated at and exact curves from the snapshots."""
    folder, _, record = done
    assert main(["analyse", "equilibrium", str(folder / "runs" / "tiny")]) == 0
    out = capsys.readouterr().out
    assert "## medoe (4 runs; evaluated at T = 0.5)" in out and "## naive (4 runs; evaluated at T = 1.0)" in out
    assert "Sub-optimal (paper) | 90 | 63" in out
    eq = json.loads((Path(record.finetune.dir) / "equilibrium.json").read_text())
    for arm, e in eq["arms"].items():
        assert e["runs"] == 4 and len(e["table1"]["suboptimal"]) == 11
        assert all(0.0 <= v <= 1.0 for v in e["exact_per_run"]["t1"])
        assert e["exact_curve"]["steps"] == [0, 8000, 16000, 24000, 32000]
    # MEDoE learns and is evaluated at T_base = 0.5: its own-temperature return differs from its T = 1 one
    assert eq["arms"]["medoe"]["exact"]["own"] != eq["arms"]["medoe"]["exact"]["t1"]
    assert eq["arms"]["naive"]["exact"]["own"] == eq["arms"]["naive"]["exact"]["t1"]
    baseline = Path(record.baselines[0].dir) / "equilibrium.json"
    assert json.loads(baseline.read_text())["arms"]["tiny-ippo"]["runs"] == 2


def test_rerun_skips_every_stage(done):
    folder, path, record = done
    lines = []
    again = run_curriculum(path, log=lines.append)
    assert all("skipped" in line for line in lines), lines
    assert again.finetune.summary.per_run == record.finetune.summary.per_run


def test_zoo_round_trip_is_exact(done):
    folder, _, record = done
    stage = next(s for s in record.stages if s.stage == "att")
    _, state = load_checkpoint(stage.dir)
    team = zoo_lib.load_team(folder / "zoo", stage.teams[1])
    body = team.manifest
    assert body["seed"] == 1 and body["steps"] == 4000 and body["schema"] == zoo_lib.SCHEMA_VERSION
    assert body["task"]["config"]["id"] == "chainball-11-att" and "hash" in body["task"]
    assert body["hyperparameters"]["n_epochs"] == 1 and "eval/normalised_return" in body["evaluation"]
    for a, agent in enumerate(["alice", "bob"]):
        entry = team.agents[agent]
        np.testing.assert_array_equal(entry.flat["actor/w"], state["state"]["params"]["actor"]["w"][1, a])
        np.testing.assert_array_equal(entry.flat["critic/w"], state["state"]["params"]["critic"]["w"][1, a])
        rows = state["state"]["experience"]["data"][1, :, a]
        np.testing.assert_array_equal(entry.experience, np.eye(13, dtype=np.float32)[rows])
        assert entry.signature.obs_shape == (13,) and entry.signature.n_actions == 4
        assert body["agents"][agent]["signature"]["obs"]["shape"] == [13]            # as the manifest stores it
    assert not any(Path(p).is_absolute() for p in json.dumps(body["agents"]).split('"') if p.endswith(".npz"))


def test_a_zoo_can_be_copied(done, tmp_path):
    folder, _, record = done
    shutil.copytree(folder / "zoo", tmp_path / "elsewhere")
    ref = record.stages[0].teams[0]
    assert zoo_lib.verify(tmp_path / "elsewhere" / ref) == []
    zoo_lib.load_team(tmp_path / "elsewhere", ref)


def test_corrupted_zoo_files_are_reported_not_loaded(done, tmp_path, capsys):
    folder, _, record = done
    root = tmp_path / "zoo"
    shutil.copytree(folder / "zoo", root)
    ref = record.stages[0].teams[0]
    entry = root / ref
    weights = entry / "alice.safetensors"
    weights.write_bytes(weights.read_bytes()[:-7])                          # truncated
    exp = entry / "bob.experience.npz"
    data = bytearray(exp.read_bytes())
    data[len(data) // 2] ^= 0xFF
    exp.write_bytes(bytes(data))                                          # altered
    (entry / "bob.safetensors").unlink()                                  # missing
    problems = "\n".join(zoo_lib.verify(entry))
    assert "alice.safetensors" in problems and "truncated" in problems
    assert "bob.experience.npz" in problems and "altered" in problems
    assert "bob.safetensors: missing" in problems
    with pytest.raises(zoo_lib.ZooError, match="damaged and was not loaded"):
        zoo_lib.load_team(root, ref)
    assert main(["zoo", "--zoo", str(root), "verify"]) == 1
    assert "DAMAGED" in capsys.readouterr().out
    (entry / "team.json").write_text("{not json")
    assert "not valid JSON" in zoo_lib.verify(entry)[0]


def test_zoo_cli_and_doe_show(done, capsys):
    folder, _, record = done
    root = str(folder / "zoo")
    assert main(["zoo", "--zoo", root, "ls"]) == 0
    listing = capsys.readouterr().out
    assert listing.count("chainball-11-def/") == 2 and listing.count("combined/") == 4
    assert main(["zoo", "--zoo", root, "show", record.stages[0].teams[0]]) == 0
    assert "verify: ok" in capsys.readouterr().out
    doe_ref = next(t.ref for t in zoo_lib.list_teams(root) if t.manifest["kind"] == "doe")
    assert main(["doe", "--zoo", root, "show", doe_ref]) == 0
    out = capsys.readouterr().out.splitlines()
    table = {int(line.split()[0]): [float(v) for v in line.split()[1:]] for line in out if line[:5].strip().isdigit()}
    for s in (2, 3, 4):          # the defence drill's states: the defenders are the experts
        assert table[s][0] > 0.5 and table[s][1] > 0.5 and table[s][2] < 0.5 and table[s][3] < 0.5
    for s in (8, 9, 10):         # the attack drill's
        assert table[s][0] < 0.5 and table[s][2] > 0.5
    tmp = folder / "removed"
    shutil.copytree(folder / "zoo", tmp)
    assert main(["zoo", "--zoo", str(tmp), "rm", record.stages[0].teams[0]]) == 0
    assert not (tmp / record.stages[0].teams[0]).exists()


def test_a_zoo_stage_trained_elsewhere_is_refused(tmp_path, capsys):
    from medoe.core.io import FolderBusy
    path = write_curriculum(tmp_path)
    cfg, base = load_curriculum(path)
    curriculum = Curriculum(cfg, base, progress="off", log=lambda *_: None)
    source = curriculum.plan().tasks[0]                            # the def stage: its teams go to the zoo
    assert source.key.startswith("source:def-") and source.zoo_names
    stage = source.key.split(":", 1)[1]
    with source._zoo_stage_lock():             # another curriculum (another results folder) is training it
        assert (tmp_path / "zoo" / "chainball-11-def" / f".{stage}.lock").is_file()
        with pytest.raises(FolderBusy, match=f"zoo stage {stage} in {tmp_path / 'zoo' / 'chainball-11-def'} is in "
                                             f"use by another medoe process"):
            curriculum.run()
        assert main(["zoo", "verify", "--zoo", str(tmp_path / "zoo")]) == 0      # the lock is no entry
        assert "0 entries, 0 damaged" in capsys.readouterr().out
    assert not (tmp_path / "runs").exists()                        # nothing trained, nothing written
    assert [p.relative_to(tmp_path / "zoo") for p in (tmp_path / "zoo").rglob("*")] == [Path("chainball-11-def")]


def test_a_role_with_other_spaces_is_refused():
    tabular = zoo_lib.NetShape("tabular")
    have = zoo_lib.Signature((13,), True, 4, tabular, tabular)
    need = zoo_lib.Signature((21,), False, 4, tabular, tabular)
    with pytest.raises(zoo_lib.ZooError) as err:
        zoo_lib.check_fits("alice", "att/x", have, need, "carol")
    assert "obs (13,) one-hot" in str(err.value) and "obs (21,)" in str(err.value) and "carol" in str(err.value)


@pytest.mark.slow      # 75 s: three stages of compiles; -m slow runs it
def test_depth_two_curriculum(tmp_path):
    leaf = {"name": "att0", "task": str(CB / "att.yaml"), "team": ["alice", "bob"], "seeds": 1, "overrides": SOURCE}
    nested = {"name": "att", "task": str(CB / "att.yaml"), "team": ["carol", "dave"], "seeds": 1, "arm": "bp",
              "overrides": [*SOURCE], "sources": [leaf]}
    defence = {"name": "def", "task": str(CB / "def.yaml"), "team": ["alice", "bob"], "seeds": 1, "overrides": SOURCE}
    path = write_curriculum(tmp_path, sources=[defence, nested], baselines=[],
                            finetune={"task": str(CB / "finetune.yaml"), "arms": ["medoe"], "seeds": 1,
                                      "overrides": ["total_steps=4000", "eval.period=2000", "eval.episodes=10"]})
    record = run_curriculum(path)
    att = next(s for s in record.stages if s.stage == "att")
    assert att.steps == 8000 and record.source_steps == 12000       # N_tot is recursive
    body = zoo_lib.load_team(tmp_path / "zoo", att.teams[0]).manifest
    assert body["sources"][0].startswith("chainball-11-att/att0-") and body["labels"]["arm"] == "bp"
    assert len(record.finetune.summary.per_run) == 1


# slow: a curriculum killed at every moment is the chaos tests' (benchmarks/chaos.py, 12 kills); in the default
# suite a killed run resumes to the same result (test_runner) and a copied, half-deleted study resumes from its
# finished stages (test_a_copied_study_reports_from_itself_and_resumes_with_its_zoo_moved)
@pytest.mark.slow
def test_killed_curriculum_resumes_to_the_same_result(done, tmp_path):
    _, _, reference = done
    path = write_curriculum(tmp_path)
    code = ("import sys; from medoe.curriculum import Curriculum, load_curriculum; "
            "cfg, base = load_curriculum(sys.argv[1]); Curriculum(cfg, base, progress='off').run()")
    kill_at_first_file([sys.executable, "-c", code, str(path)], tmp_path / "runs",
                       "tiny/tiny-finetune-*/checkpoints/*.npz")
    ft_dirs = list((tmp_path / "runs").glob("tiny/tiny-finetune-*"))
    assert ft_dirs and not (ft_dirs[0] / "summary.json").exists(), "the fine-tuning finished before the kill"
    lines = []
    record = run_curriculum(path, log=lines.append)
    assert any("def" in line and "skipped" in line for line in lines)
    assert record.finetune.summary.per_run == reference.finetune.summary.per_run


def test_arms_and_reference_profile(tmp_path):
    assert arm_hyper(arm_preset("naive"), 0.005) == {"kl_coef": 0.0, "temp_boost": 1.0, "ent_boost": 1.0,
                                                       "kl_boost": 1.0, "clip_boost": 1.0}
    assert arm_hyper(arm_preset("medoe"), 0.005, list(REFERENCE_SWITCHES))["clip_eps"] == 1.0          # reference C7
    assert "clip_eps" not in arm_hyper(arm_preset("medoe"), 0.005)
    assert arm_hyper(arm_preset("medoe-T--"), 0.005)["ent_boost"] == 1.0
    assert len(set(ABLATION_CELLS)) == 8
    with pytest.raises(ConfigError, match="unknown arm 'medeo'"):
        arm_preset("medeo")
    path = write_curriculum(tmp_path, profile="reference", classifier={"batch_size": 256})
    cfg, base = load_curriculum(path)
    assert (cfg.classifier.split, cfg.classifier.max_epochs, cfg.classifier.validation_fraction) == \
        ("reference", 1, 0.1)
    task = Curriculum(cfg, base).task_config(str(CB / "finetune.yaml"), [], "finetune", "x")
    assert task.algo.reference_gae_leak
    assert task.algo.medoe.behaviour_temperature == "reference_linear" and task.algo.medoe.policy_temperature == "one"
    task = Curriculum(cfg, base).task_config(str(CB / "finetune.yaml"), [], "finetune", "x")
    assert task.algo.experience.mode == "reservoir"                # buffers are filled by the source stages
    source = Curriculum(cfg, base).task_config(str(CB / "att.yaml"), [], "sources[1]", "x", ("source",))
    assert source.algo.experience.mode == "first" and source.algo.reference_gae_leak
    assert source.algo.medoe.policy_temperature == "base"          # MEDoE's switches concern fine-tuning
    cur = Curriculum(cfg, base)
    scratch = cur.task_config(str(CB / "ippo.yaml"), [], "baselines[0]", "x", ("scratch",))
    assert (scratch.algo.n_epochs, scratch.algo.gae_lambda) == (1, 1.0)                    # reference C1
    mappo = cur.task_config(str(CB / "mappo.yaml"), [], "baselines[1]", "x", ("scratch",))
    assert mappo.algo.n_epochs == 32 and mappo.algo.reference_gae_leak
    qmix = cur.task_config(str(CB / "qmix.yaml"), [], "baselines[2]", "x", ("scratch",))
    assert qmix.algo.name == "qmix"                                 # PPO switches leave other algorithms alone
    # one switch at a time
    one = write_curriculum(tmp_path, switches=["gae_leak"], classifier={"batch_size": 256})
    cfg, base = load_curriculum(one)
    assert cfg.classifier.split != "reference"
    task = Curriculum(cfg, base).task_config(str(CB / "finetune.yaml"), [], "finetune", "x")
    assert task.algo.reference_gae_leak and task.algo.experience.mode == "reservoir"
    assert task.algo.medoe.policy_temperature == "base"
    with pytest.raises(ConfigError, match="switches: unknown switch 'gae'; expected any of clip_eps_1"):
        load_curriculum(write_curriculum(tmp_path, switches=["gae"]))


def test_reference_classifier_trains_on_the_small_split():
    from medoe.algos.doe import ClassifierConfig, train
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 1, (500, 3)) + 2, rng.normal(0, 1, (500, 3)) - 2
    _, proper = train([a, b], [0, 1], ClassifierConfig(max_epochs=20, batch_size=64))
    _, ref = train([a, b], [0, 1], ClassifierConfig(split="reference", validation_fraction=0.1, max_epochs=1,
                                                    batch_size=64))
    assert proper["train_rows"] == 800 and ref["train_rows"] == 100 and ref["epochs_run"] == 1
    assert min(proper["validation_accuracy"]) > 0.95


def test_classifiers_at_chance_are_warned_naming_the_team_agent_and_accuracy():
    """Sources whose observations look alike train classifiers at chance (~0.5): warned below chance + 0.2 x
    (1 - chance), 0.6 for two equal sources; a clear pair of sources is not warned."""
    from medoe.algos.doe import ClassifierConfig, chance_accuracy, chance_warnings, train
    rng = np.random.default_rng(0)
    same = [rng.normal(0, 1, (300, 3)) for _ in range(2)]
    _, report = train(same, [0, 1], ClassifierConfig(max_epochs=3, batch_size=64))
    chance = chance_accuracy([300, 300], [0, 1])
    assert chance == [0.5, 0.5]
    warned = chance_warnings("def+att", ["alice", "carol"], report["validation_accuracy"], chance)
    assert [(w["team"], w["agent"]) for w in warned] == [("def+att", "alice"), ("def+att", "carol")]
    acc = report["validation_accuracy"][0]
    assert warned[0]["threshold"] == pytest.approx(0.6) and warned[0]["validation_accuracy"] == acc
    assert "team def+att, agent alice is at chance: validation accuracy " + f"{acc:.3f}" in warned[0]["message"]
    assert chance_warnings("t", ["a", "b"], [0.59, 0.61]) == chance_warnings("t", ["a"], [0.59])
    assert chance_accuracy([100, 100, 100], [0, 1, 2]) == pytest.approx([2 / 3] * 3)
    assert [w["agent"] for w in chance_warnings("t", ["a", "b"], [0.72, 0.74], [2 / 3] * 2)] == ["a"]
    assert chance_warnings("t", ["a"], [float("nan")])           # no accuracy at all is at chance too


def test_bad_curriculum_input_names_the_field(tmp_path):
    path = write_curriculum(tmp_path, profile="papr")
    with pytest.raises(ConfigError, match="profile"):
        load_curriculum(path)
    bad_team = write_curriculum(tmp_path, sources=[{"name": "def", "task": str(CB / "def.yaml"),
                                                    "team": ["alice", "zed"], "seeds": 1}])
    cfg, base = load_curriculum(bad_team)
    with pytest.raises(ConfigError, match=r"sources\[0\].team"):
        Curriculum(cfg, base, progress="off").run()
    # a training config given to curriculum run, and a curriculum to train: each names the other command
    with pytest.raises(ConfigError, match="this is a training config .*: run it with medoe train"):
        load_curriculum(CB / "ippo.yaml")
    with pytest.raises(ConfigError, match="this is a curriculum .*: run it with medoe curriculum run"):
        from medoe.train.config import load_config
        load_config(ROOT / "configs" / "chainball" / "curriculum.yaml")


def test_declared_zero_padding():
    import jax
    from medoe.envs.build import build_env
    cfg = load_config_text(["obs_pad_to=16"])
    env = build_env(cfg)
    obs, state = env.reset(jax.random.PRNGKey(0))
    assert obs.shape == (2, 16) and float(obs[:, 13:].sum()) == 0 and float(obs.sum()) == 2.0
    obs, *_ = env.step(jax.random.PRNGKey(1), state, jax.numpy.zeros(2, jax.numpy.int32))
    assert obs.shape == (2, 16)
    sig = zoo_lib.signature(env, cfg.algo.actor, cfg.algo.critic, cfg.obs_pad_to)
    assert sig.to_json()["obs"] == {"shape": [16], "one_hot": True, "padded_to": 16}
    with pytest.raises(ConfigError, match="obs_pad_to: got 5"):
        build_env(load_config_text(["obs_pad_to=5"]))


def load_config_text(overrides):
    from medoe.train.config import load_config
    return load_config(CB / "att.yaml", overrides)


def test_forgetting_evaluates_snapshots_back_in_the_source_tasks(done, capsys):
    folder, _, record = done
    run_dir = Path(record.finetune.dir)
    snaps = sorted((run_dir / "snapshots").glob("update-*.npz"))
    assert len(snaps) == 5                                    # the start and every quarter
    assert main(["forgetting", str(run_dir), "--zoo", str(folder / "zoo"), "--episodes", "20"]) == 0
    result = json.loads((run_dir / "forgetting.json").read_text())
    assert (run_dir / "forgetting.png").stat().st_size > 1000
    assert sorted(result["curves"]) == ["chainball-11-att (carol, dave)", "chainball-11-def (alice, bob)"]
    for arms in result["curves"].values():
        assert sorted(arms) == ["bp", "medoe", "naive"]
        assert arms["naive"]["steps"] == [0, 8000, 16000, 24000, 32000] and arms["naive"]["runs"] == 4
        # every arm starts from the same source agents; naive and bp evaluate them at the same temperature
        assert arms["naive"]["mean"][0] == arms["bp"]["mean"][0]
        assert all(-1e-4 <= m <= 1.0 + 1e-4 for a in arms.values() for m in a["mean"])
    assert "source task chainball-11-def (alice, bob):" in capsys.readouterr().out


def test_the_python_api_loads_a_zoo_team_and_a_fine_tuned_run(done, tmp_path):
    import jax
    import medoe
    from medoe.algos import make_algo, run_eval_temperatures
    from medoe.envs.base import episode_returns
    folder, _, record = done
    ref = record.stages[0].teams[0]
    team = medoe.load_team(folder / "zoo", ref)
    env = team.make_env()
    assert team.agents == env.agents == ("alice", "bob")
    episodes = team.rollout(jax.random.PRNGKey(3), episodes=5)
    # the episodes the evaluator plays with the same key, and their lengths within the env's limit
    expected = episode_returns(env, jax.random.PRNGKey(3), 5, lambda obs, k: team.act(obs, k))
    np.testing.assert_allclose(np.asarray(episodes.returns), np.asarray(expected), rtol=1e-6)
    assert episodes.action.shape == (5, env.max_steps, 2) and 1 <= int(episodes.length.min())
    assert jax.jit(team.act)(episodes.obs[:, 0], jax.random.PRNGKey(0)).shape == (5, 2)      # batched, jit-able

    ft = Path(record.finetune.dir)
    population = json.loads((ft / "population.json").read_text())["runs"]
    k = next(i for i, r in enumerate(population) if r["labels"]["arm"] == "medoe")
    run = medoe.load_run(ft, run=k)
    cfg = run.config
    from medoe.algos.ppo import PPO
    modulated = PPO(cfg.algo, run.make_env(), doe="table")
    assert run.temperature == pytest.approx(
        float(run_eval_temperatures(modulated, cfg.eval.temperature, [population[k]["hyper"]])[0]))
    assert run.agents == ("alice", "bob", "carol", "dave") and make_algo(cfg.algo, run.make_env()) is not None
    with pytest.raises(ConfigError, match="not a run folder"):
        medoe.load_run(folder / "zoo")
    with pytest.raises(ConfigError, match=r"^run: got 99; "):
        medoe.load_run(ft, run=99)


def test_render_draws_the_episodes_the_evaluator_plays(done, tmp_path):
    import jax
    import medoe
    from medoe.render import frames_of, load_target, render
    folder, _, record = done
    ref = record.stages[0].teams[0]
    team_dir = zoo_lib.team_dir(folder / "zoo", ref)
    gif, frames, _ = render(team_dir, episodes=2, seed=5, out=tmp_path / "team.gif", mp4=False)
    import os
    here = os.getcwd()
    os.chdir(tmp_path)
    try:                          # a zoo team's GIF goes to the working directory, never into the zoo
        default, _, _ = render(team_dir, episodes=1, seed=5, mp4=False)
    finally:
        os.chdir(here)
    assert default == Path(f"render-{team_dir.parent.name}-{team_dir.name}-seed5.gif")
    assert (tmp_path / default).is_file() and not list(team_dir.glob("*.gif"))
    policy = load_target(team_dir)
    played = policy.rollout(jax.random.PRNGKey(5), episodes=2)
    assert len(frames) == int(played.length.sum())                       # a frame per step of each episode
    drawn = [f.state["loc"] for f in frames if f.episode == 1]
    assert drawn == [int(x) for x in played.state.loc[1, :int(played.length[1])]]
    from PIL import Image
    assert Image.open(gif).n_frames == len(frames)
    with pytest.raises(ConfigError, match="neither a run folder"):
        load_target(tmp_path)


def test_render_draws_the_overcooked_kitchen_as_the_env_moves():
    import jax
    from medoe.api import Policy
    from medoe.envs.overcooked import unpack_state
    from medoe.render import frames_of
    from medoe.train.config import load_config
    cfg = load_config(ROOT / "configs/overcooked/ippo.yaml", ["env.max_steps=12", "algo.actor.hidden=[16]",
                                                             "algo.critic.hidden=[16]"])
    policy = Policy.untrained(cfg)
    key = jax.random.PRNGKey(1)
    played = policy.rollout(key, episodes=1)
    frames = frames_of(policy, played)
    assert len(frames) == int(played.length[0]) == 12
    # the env's own trajectory: reset and step it by hand with the drawn actions and the evaluation's keys
    env = policy.make_env()
    k_reset, k_run = jax.random.split(key)
    _, state = env.reset(jax.random.split(k_reset, 1)[0])
    step = jax.jit(env.step)
    for t, (f, k) in enumerate(zip(frames, jax.random.split(k_run, env.max_steps))):
        truth = unpack_state(state)
        assert f.state["pos"] == truth["pos"] and f.state["ori"] == truth["ori"]
        assert (f.state["plate"], f.state["tomato"], f.state["chopped"]) == (truth["plate"], truth["tomato"],
                                                                             truth["chopped"])
        assert f.image.ndim == 3 and f.image.dtype == np.uint8
        _, state, _, _, _ = step(jax.random.split(k, 2)[1], state, played.action[0, t])


def test_the_report_links_a_medoe_and_a_naive_episode_of_the_same_team(done, tmp_path):
    from medoe.analysis.report import report
    folder, _, _ = done
    results = tmp_path / "results"
    shutil.copytree(folder / "runs", results)
    report(results, render_episodes=False)
    assert "## Episodes" not in (results / "report.md").read_text() and not list(results.glob("episode-*.gif"))
    report(results)
    text = (results / "report.md").read_text()
    assert "## Episodes" in text and "(episode-chainball-medoe.gif)" in text and "(episode-chainball-naive.gif)" in text
    assert (results / "episode-chainball-medoe.gif").stat().st_size > 0
    # a curriculum without a MEDoE and Naive STC pair (an ablation grid's arms) met first does not hide the next
    import dataclasses
    from medoe.analysis.report import episode_gifs
    from medoe.core.records import read_curriculum
    record_path = next(results.rglob("curriculum.json"))
    record = read_curriculum(record_path)
    grid = tmp_path / "grid" / "stage"
    grid.mkdir(parents=True)
    (grid / "population.json").write_text(json.dumps({"runs": [{"labels": {"arm": "medoe-Tak", "team": "x"}}]}))
    ablation = dataclasses.replace(record, finetune=dataclasses.replace(record.finetune, dir=str(grid)))
    lines, _ = episode_gifs([(grid.parent / "curriculum.json", ablation), (record_path, record)], tmp_path)
    assert len(lines) == 1 and "episode-chainball-medoe.gif" in lines[0]


def test_trackers_added_to_a_finished_curriculum_reuse_every_stage_and_log_the_curriculum(done):
    """(Last in this file: it rewrites the fixture's curriculum.json.) Trackers are no part of a stage's
    identity: every stage is reused, none trained again, and MLflow gets the curriculum's own run."""
    pytest.importorskip("mlflow", reason="pip install 'medoe[mlflow]'")
    from mlflow.tracking import MlflowClient
    folder, path, record = done
    cfg, base = load_curriculum(path)
    uri = f"sqlite:///{folder / 'mlflow.db'}"
    cfg.task_overrides = [*cfg.task_overrides, "log.trackers=[tensorboard, mlflow]", f"log.mlflow.tracking_uri={uri}"]
    again = Curriculum(cfg, base, progress="off", log=lambda *_: None).run()
    assert again.finetune.dir == record.finetune.dir
    ledgers = list((folder / "runs").rglob("trackers.json"))                  # no population trained again:
    assert ledgers == [folder / "runs" / cfg.name / "trackers.json"]           # the curriculum's own run only
    client = MlflowClient(tracking_uri=uri)
    experiment = client.get_experiment_by_name(cfg.name)       # artefacts beside the database, not in the cwd
    assert experiment.artifact_location.startswith((folder / "artifacts").as_uri())
    runs = client.search_runs([experiment.experiment_id])
    child = next(r for r in runs if r.info.run_name == "curriculum")
    assert {a.path for a in client.list_artifacts(child.info.run_id)} == {"curriculum.json", "curves.png"}


def test_a_copied_study_reports_from_itself_and_resumes_with_its_zoo_moved(done, tmp_path, monkeypatch):
    """Records name folders relative to themselves: a copy of a study, its original damaged, gives the same
    report byte for byte; an old record naming absolute paths is read from beside itself first; and with the
    zoo moved, the curriculum resumes (its sources found in the moved zoo, the fine-tuning trained again)."""
    import warnings
    from medoe.analysis.report import report
    from medoe.core.records import RecordPathWarning
    folder, _, reference = done
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1798761600")          # the report's "written" time, fixed
    original, copy = tmp_path / "original", tmp_path / "copy"
    shutil.copytree(folder, original)
    record_file = original / "runs" / "tiny" / "curriculum.json"
    stored = json.loads(record_file.read_text())
    named = [s["dir"] for s in stored["stages"]] + [stored["finetune"]["dir"]] + [b["dir"] for b in stored["baselines"]]
    assert named and not any(Path(d).is_absolute() for d in named), named
    # no file medoe wrote names the study's own absolute folder (the curriculum.yaml given to it does, and
    # trackers.json holds the address of the tracker's store, an absolute URI as MLflow takes it)
    hits = [p.relative_to(original) for p in original.rglob("*") if p.is_file()
            and p.name not in ("curriculum.yaml", "trackers.json")
            and p.suffix in (".json", ".yaml", ".jsonl", ".md", ".csv") and str(folder) in p.read_text()]
    assert hits == [], hits
    report(original / "runs", render_episodes=False)
    expected = {f: (original / "runs" / f).read_bytes() for f in ("report.md", "results.csv", "report.json")}
    assert str(tmp_path) not in expected["report.md"].decode()
    shutil.copytree(original, copy)
    for stage in (original / "runs" / "tiny").iterdir():              # the original damaged
        if stage.is_dir():
            shutil.rmtree(stage)
    report(copy / "runs", render_episodes=False)
    assert {f: (copy / "runs" / f).read_bytes() for f in expected} == expected
    # an old record (absolute paths, of the damaged original) beside its own copies: reads the copies, silently
    old = dict(stored, stages=[dict(s, dir=str(original / "runs" / "tiny" / s["dir"])) for s in stored["stages"]],
               finetune=dict(stored["finetune"], dir=str(original / "runs" / "tiny" / stored["finetune"]["dir"])),
               baselines=[dict(b, dir=str(original / "runs" / "tiny" / b["dir"])) for b in stored["baselines"]])
    (copy / "runs" / "tiny" / "curriculum.json").write_text(json.dumps(old))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RecordPathWarning)
        report(copy / "runs", render_episodes=False)
    assert (copy / "runs" / "report.md").read_bytes() == expected["report.md"]
    # the zoo moved, the fine-tuning gone: the sources are found in the moved zoo, the fine-tuning retrained
    (copy / "zoo").rename(copy / "zoo-moved")
    for stage in (copy / "runs" / "tiny").glob("tiny-finetune-*"):
        shutil.rmtree(stage)
    lines = []
    record = run_curriculum(write_curriculum(copy, zoo=str(copy / "zoo-moved")), log=lines.append)
    assert any("def" in line and "skipped" in line for line in lines), lines
    assert record.finetune.summary.per_run == reference.finetune.summary.per_run


def test_every_command_takes_relative_folders_from_any_working_directory(done, tmp_path, monkeypatch, capsys):
    """A study named by relative paths, from a working directory that is neither the checkout nor the study's:
    the curriculum resumes (every stage found and skipped), report, export and render read it, and so does
    the Python API. (The doubled path: a record's folders were resolved against the record's own relative
    folder, then joined to it a second time by the report.)"""
    import medoe
    folder, _, record = done
    shutil.copytree(folder, tmp_path / "work" / "study")
    monkeypatch.chdir(tmp_path / "work")
    spec = yaml.safe_load((folder / "curriculum.yaml").read_text())
    Path("tiny.yaml").write_text(yaml.safe_dump({**spec, "zoo": "study/zoo", "out_dir": "study/runs"}))
    assert main(["curriculum", "run", "tiny.yaml", "--progress", "off"]) == 0
    out = capsys.readouterr().out
    stages = [line for line in out.splitlines() if line.startswith("[")]
    assert len(stages) == 4 and all(line.endswith("; skipped") for line in stages), out
    assert main(["report", "study/runs", "--no-render"]) == 0
    assert "study/runs/report.md: " in capsys.readouterr().out and Path("study/runs/report.md").is_file()
    assert main(["export", "study/runs", "--format", "csv-long", "--out", "exported"]) == 0
    assert Path("exported/results-long.csv").stat().st_size > 0
    stage = Path("study/runs/tiny") / Path(record.finetune.dir).name
    assert main(["render", str(stage), "--run", "1", "--out", "episode.gif", "--no-mp4"]) == 0
    assert Path("episode.gif").stat().st_size > 0
    baseline = next(Path("study/runs/tiny").glob("baseline-ippo-*"))
    assert main(["train", "--resume", str(baseline), "--progress", "off"]) == 0    # finished: nothing to train
    assert "resuming 2 run(s); results in study/runs/tiny/baseline-ippo-" in capsys.readouterr().out
    population = (stage / "population.json").read_text()       # a stage's arms x teams: its own command's
    assert main(["train", "--resume", str(stage), "--progress", "off"]) == 2
    assert "holds a curriculum stage's 12 runs (arms bp, medoe, naive)" in capsys.readouterr().err
    assert (stage / "population.json").read_text() == population
    shutil.copytree(stage, "bare")
    shutil.rmtree("bare/checkpoints")                # render without a checkpoint: one line, nothing written
    assert main(["render", "bare", "--out", "bare.gif", "--no-mp4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["medoe: error: bare: no checkpoint to load (bare/checkpoints is gone; a run's weights are kept "
                   "only there); train it again with: medoe train --resume bare (it starts from step 0)"]
    assert not Path("bare.gif").exists()
    run = medoe.load_run(stage, run=1)
    team = medoe.load_team("study/zoo", record.stages[0].teams[0])
    assert run.agents == ("alice", "bob", "carol", "dave") and team.agents == ("alice", "bob")


def test_an_absolute_record_path_not_beside_the_record_is_read_with_a_warning(tmp_path):
    from medoe.core.records import RecordPathWarning, recorded_dir
    elsewhere = tmp_path / "elsewhere" / "stage-1"
    elsewhere.mkdir(parents=True)
    record = tmp_path / "study" / "curriculum.json"
    record.parent.mkdir()
    with pytest.warns(RecordPathWarning, match="absolute path"):
        assert recorded_dir(str(elsewhere), record) == str(elsewhere)
    (record.parent / "stage-1").mkdir()                       # beside the record: preferred, no warning
    assert recorded_dir(str(elsewhere), record) == str(record.parent / "stage-1")
    assert recorded_dir("stage-1", record) == str(record.parent / "stage-1")
