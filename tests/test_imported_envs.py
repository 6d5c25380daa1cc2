"""Environments by import path (``env: {id: "module:callable", ...}``): our contract, duck-typed objects and
JaxMARL's ``MultiAgentEnv`` (against the real jaxmarl package), trained inside the compiled loop."""

import importlib.util
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from medoe.core.config import ConfigError, to_dict  # noqa: E402
from medoe.train.trainers import Trainer  # noqa: E402
from medoe.envs.build import build_env  # noqa: E402
from medoe.train.config import load_config  # noqa: E402

TINY_MLP = ["algo.name=ippo", "algo.actor={kind: mlp, hidden: [16]}", "algo.critic={kind: mlp, hidden: [16]}",
            "algo.n_envs=8", "algo.n_steps=25", "algo.n_epochs=1", "seeds=2", "eval.episodes=4",
            "eval.period=0", "log.tensorboard=false", "checkpoint.period=0"]


def test_import_path_arguments_are_checked_against_the_signature():
    cfg = load_config(None, ["env={id: 'byo_envs:chainball', spawn: 3}"])
    assert to_dict(cfg.env) == {"id": "byo_envs:chainball", "spawn": 3}     # recorded as written
    assert build_env(cfg).obs_dim == 13
    again = load_config(None, [f"env={to_dict(cfg.env)}"])
    assert to_dict(again.env) == to_dict(cfg.env)
    for section, message in [("{id: 'byo_envs:chainball', spwn: 3}", r"env\.spwn: not an argument of .*spawn, "
                                                                     r"n_locations"),
                             ("{id: 'byo_envs:chainball', spawn: many}", r"env\.spawn: got 'many'; expected an "
                                                                         r"integer"),
                             ("{id: 'no_such_module:make'}", r"env\.id: cannot import module 'no_such_module'"),
                             ("{id: 'byo_envs:chainbal'}", r"env\.id: module 'byo_envs' has no 'chainbal'"),
                             ("{id: 'chainball-12'}", r"module:callable")]:
        with pytest.raises(ConfigError, match=message):
            load_config(None, [f"env={section}"])
    with pytest.raises(ConfigError, match=r"returned a builtins\.object; expected an environment"):
        build_env(load_config(None, ["env={id: 'byo_envs:not_an_env'}"]))
    with pytest.raises(ConfigError) as raised:             # the user's exception as one line of ours
        build_env(load_config(None, ["env={id: 'byo_envs:broken_factory', size: 7}"]))
    line = str(raised.value)
    assert "\n" not in line and line.startswith("env.id 'byo_envs:broken_factory': the factory raised ValueError: "
                                                "no map of size 7 (at ") and "byo_envs.py:" in line


def test_a_duck_typed_env_trains_in_the_compiled_loop(tmp_path):
    cfg = load_config(None, ["env={id: 'byo_envs:Duck'}", "algo.name=ippo", "algo.actor={kind: mlp, hidden: [8]}",
                             "algo.critic={kind: mlp, hidden: [8]}", "total_steps=2000", "seeds=2",
                             "eval.episodes=4", "eval.period=0", "log.tensorboard=false"])
    summary = Trainer(cfg, tmp_path / "duck", progress="off").run()
    assert summary.env == "byo_envs:Duck" and len(summary.per_run) == 2


needs_jaxmarl = pytest.mark.skipif(importlib.util.find_spec("jaxmarl") is None, reason="pip install -e '.[jaxmarl]'")


@needs_jaxmarl
def test_a_jaxmarl_env_is_wrapped_into_the_contract():
    cfg = load_config(None, ["env={id: 'jaxmarl:make', env_id: MPE_simple_spread_v3, num_agents: 3}"])
    env = build_env(cfg)
    assert env.agents == ("agent_0", "agent_1", "agent_2") and env.obs_dim == 18 and env.n_actions == 5
    assert env.state_dim == 54
    obs, state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert obs.shape == (3, 18)
    inner_obs, _ = env.inner.reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(obs[1], inner_obs["agent_1"])

    def ends(env, steps):
        step, state, out = jax.jit(env.step_env), env.reset(jax.random.PRNGKey(0))[1], []
        for t in range(steps):
            _, state, reward, terminated, truncated = step(jax.random.PRNGKey(t), state, np.zeros(3, np.int32))
            out.append((bool(terminated), bool(truncated)))
        return reward, out
    # episodes end where JaxMARL's own loop ends them: its MPE reports done at its 26th step (max_steps 25)
    reward, own = ends(env, 26)
    assert env.inner.max_steps == 25 and env.max_steps == 26
    assert reward.shape == (3,) and own[-1] == (False, True) and not any(any(e) for e in own[:-1])
    capped = build_env(load_config(None, ["env={id: 'jaxmarl:make', env_id: MPE_simple_spread_v3, num_agents: 3, "
                                          "episode_limit: 25}"]))
    _, cut = ends(capped, 25)
    assert capped.max_steps == 25 and cut[-1] == (False, True) and not any(any(e) for e in cut[:-1])


@needs_jaxmarl
@pytest.mark.parametrize("env_id,limit", [
    ("byo_envs:relay, max_steps: 8", 9),                          # a JaxMARL-style env that compiles at once
    pytest.param("medoe.examples.jaxmarl_envs:overcooked, layout: cramped_room, max_steps: 40", 41,
                 marks=pytest.mark.slow)])                     # JaxMARL's own Overcooked: ~40 s to compile here
def test_shaping_reads_the_env_info_and_counts_only_in_what_is_learned(env_id, limit):
    from medoe.envs.imported import ShapingConfig
    from medoe.algos import make_algo
    env_text = f"env={{id: {env_id}, shaping: {{key: shaped_reward, anneal_steps: 1000}}}}"
    cfg = load_config(None, [env_text, "algo.actor={kind: mlp, hidden: [8]}", "algo.critic={kind: mlp, hidden: [8]}",
                             "algo.n_envs=2", "algo.n_steps=40", "algo.n_epochs=1"])
    assert cfg.env.shaping == ShapingConfig("shaped_reward", 1000.0)
    env = build_env(cfg)
    assert env.max_steps == limit and "reward shaping" in env.describe()
    assert [float(ShapingConfig(anneal_steps=1000).coefficient(s)) for s in (0, 250, 1000, 5000)] == [1, 0.75, 0, 0]
    algo = make_algo(cfg.algo, env)
    state, hp = algo.init(jax.random.PRNGKey(0)), algo.default_hyper()
    state = state._replace(update=np.int32(3))                 # 3 updates of 80 steps done: coefficient 0.76
    _, _, episodes, traj, shaped = jax.jit(algo.rollout)(state, hp, jax.random.PRNGKey(1))
    task_reward = np.asarray(traj.reward) - 0.76 * np.asarray(shaped)
    np.testing.assert_allclose(np.asarray(episodes.return_sum), task_reward.sum(axis=(0, 1)), atol=1e-4)
    assert float(np.abs(np.asarray(shaped)).sum()) > 0 or "overcooked" in env_id   # (relay pays for action 1)
    with pytest.raises(ConfigError, match=r"^env\.shaping\.key: got 'nope'"):
        bad = build_env(load_config(None, [env_text.replace("shaped_reward", "nope")]))
        jax.eval_shape(bad.step_env, jax.random.PRNGKey(0), bad.reset(jax.random.PRNGKey(0))[1], np.zeros(2, np.int32))
    with pytest.raises(ConfigError, match=r"^env\.shaping: byo_envs:chainball has medoe's contract"):
        build_env(load_config(None, ["env={id: 'byo_envs:chainball', shaping: {key: x}}"]))


def write(folder: Path, name: str, env: str, steps: int, extra=()) -> str:
    lines = [f"env: {env}", "algo:", "  name: ippo", "  actor: {kind: mlp, hidden: [16]}",
             "  critic: {kind: mlp, hidden: [16]}", "  n_envs: 4", "  n_steps: 25", "  n_epochs: 1",
             "  experience: {size: 200}", f"total_steps: {steps}", "eval: {period: 0, episodes: 4}",
             "checkpoint: {period: 0}", "log: {tensorboard: false}", *extra]
    (folder / f"{name}.yaml").write_text("\n".join(lines) + "\n")
    return f"{name}.yaml"


def tiny_curriculum(folder: Path, target: str, drill: str, pad: bool = True, arms=("naive", "medoe"),
                    baselines: bool = True):
    """Two one-agent drills (each agent of a two-agent target learns alone), Naive STC and MEDoE, IPPO."""
    import yaml
    folder.mkdir(parents=True, exist_ok=True)
    pad_line = ["obs_pad_to: 12"] if pad else []
    spec = {"name": "byo", "zoo": str(folder / "zoo"), "out_dir": str(folder / "runs"),
            "agents": ["agent_0", "agent_1"],
            "sources": [{"name": "left", "task": write(folder, "drill", drill, 400, pad_line), "team": ["agent_0"],
                         "seeds": 1},
                        {"name": "right", "task": "drill.yaml", "team": ["agent_1"], "seeds": 1}],
            "classifier": {"max_epochs": 2, "batch_size": 64},
            "finetune": {"task": write(folder, "target", target, 400), "arms": list(arms), "seeds": 1},
            "baselines": [{"name": "ippo", "task": "target.yaml", "seeds": 1}] if baselines else []}
    (folder / "curriculum.yaml").write_text(yaml.safe_dump(spec))
    from medoe.curriculum import Curriculum, load_curriculum
    cfg, base = load_curriculum(folder / "curriculum.yaml")
    return Curriculum(cfg, base, progress="off", log=lambda *_: None).run()


JAXMARL_TARGET = "{id: 'jaxmarl:make', env_id: MPE_simple_spread_v3, num_agents: 2, num_landmarks: 2}"
JAXMARL_DRILL = "{id: 'jaxmarl:make', env_id: MPE_simple_v3}"


@needs_jaxmarl
@pytest.mark.slow     # ~50 s; the wrapping itself: test_a_jaxmarl_env_is_wrapped_into_the_contract
def test_a_curriculum_on_jaxmarl_environments(tmp_path):
    """Sources, zoo, classifiers, Naive STC and MEDoE, all inside the compiled loop; then a target whose
    observation is larger than the drill agents' (padded) one is refused, naming both signatures."""
    record = tiny_curriculum(tmp_path, JAXMARL_TARGET, JAXMARL_DRILL, baselines=False)
    assert [r.arm for r in record.finetune.summary.per_run] == ["naive", "medoe"]
    assert np.isfinite(record.finetune.summary.final.mean)
    manifest = next((tmp_path / "zoo").glob("jaxmarl:make/left-*/team.json")).read_text()
    assert '"env_id": "MPE_simple_v3"' in manifest           # the zoo records the import path and arguments
    assert "env_id: MPE_simple_spread_v3" in (Path(record.finetune.dir) / "config.yaml").read_text()
    from medoe import zoo as zoo_lib
    wider = JAXMARL_TARGET.replace("num_landmarks: 2", "num_landmarks: 3")          # observation 14, not 12
    with pytest.raises(zoo_lib.ZooError, match=r"cannot fill role 'agent_0': the agent has \[obs \(12,\).*the "
                                               r"role needs \[obs \(14,\)"):
        tiny_curriculum(tmp_path, wider, JAXMARL_DRILL, baselines=False)


PZ_TARGET = "{id: 'mpe2.simple_spread_v4:parallel_env', N: 2, max_cycles: 25}"
PZ_DRILL = "{id: 'mpe2.simple_v3:parallel_env', max_cycles: 25}"


def test_a_pettingzoo_env_is_taken_onto_the_host_loop():
    pytest.importorskip("mpe2")
    from medoe.train.trainers import is_host_config
    cfg = load_config(None, [f"env={PZ_TARGET}", "total_steps=400", *TINY_MLP])
    assert is_host_config(cfg)
    env = build_env(cfg)
    assert env.agents == ("agent_0", "agent_1") and env.obs_dim == 12 and env.max_steps == 25


@pytest.mark.slow     # ~45 s; host-loop training of a PettingZoo env: the episode_limit test below
def test_a_pettingzoo_env_trains_on_the_host_in_a_curriculum(tmp_path):
    pytest.importorskip("mpe2")
    record = tiny_curriculum(tmp_path / "curriculum", PZ_TARGET, PZ_DRILL)
    assert len(record.finetune.summary.per_run) == 2 and record.baselines[0].summary.runs == 1


def test_a_pettingzoo_env_with_its_length_under_another_name_takes_env_episode_limit(tmp_path):
    """``env.episode_limit`` is medoe's key (not passed to the callable), validated and recorded; a resumed
    host-loop run says it is not bit-identical."""
    from medoe.train.trainers import make_trainer
    with pytest.raises(ConfigError, match=r"^env\.episode_limit: missing; byo_envs:countdown has no episode "
                                          r"limit .*episode_limit: N"):
        build_env(load_config(None, ["env={id: 'byo_envs:countdown'}"]))
    for bad in ("0", "-3", "2.5", "true", "long"):
        with pytest.raises(ConfigError, match=r"^env\.episode_limit: got .*; expected a positive integer"):
            load_config(None, [f"env={{id: 'byo_envs:countdown', episode_limit: {bad}}}"])
    with pytest.raises(ConfigError, match=r"^env\.episode_limit: got 5; byo_envs:chainball declares max_steps 90"):
        build_env(load_config(None, ["env={id: 'byo_envs:chainball', episode_limit: 5}"]))
    cfg = load_config(None, ["env={id: 'byo_envs:countdown', length: 4, episode_limit: 4}", "total_steps=64",
                             *TINY_MLP, "algo.n_envs=2", "algo.n_steps=8", "seeds=1", "checkpoint.period=32"])
    assert cfg.env.kwargs == {"length": 4} and cfg.env.episode_limit == 4        # the callable never gets it
    assert to_dict(cfg.env) == {"id": "byo_envs:countdown", "length": 4, "episode_limit": 4}
    assert build_env(load_config(None, ["env.id=byo_envs:countdown", "env.episode_limit=7"])).max_steps == 7
    env = build_env(cfg)
    assert env.max_steps == 4 and env.agents == ("a", "b")
    out = tmp_path / "countdown"
    trainer = make_trainer(cfg, out, progress="off")
    summary = trainer.run()                         # (one compile: the host loop's resume message is below)
    assert np.isfinite(summary.final.mean)
    assert "episode_limit: 4" in (out / "config.yaml").read_text()
    assert load_config(out / "config.yaml").env == cfg.env
    # what "resuming from update N" says on the host loop (a ParallelEnv cannot be restored: it is reset)
    assert trainer.stepper.resume_note.startswith("; environments reset (") and "not bit-identical" in trainer.stepper.resume_note


@needs_jaxmarl
def test_the_worked_examples_glue_lays_drill_observations_out_in_the_targets_slots():
    pytest.importorskip("mpe2")
    from medoe.examples.mpe_spread import _layout, jaxmarl_spread, pettingzoo_spread
    index = _layout(2, 2, 4, 4)
    # own 4, landmarks 2 of 4 slots, the other agent 1 of 3 slots, its message 1 of 3 slots
    assert index.tolist() == [0, 1, 2, 3, 4, 5, 6, 7, -1, -1, -1, -1, 8, 9, -1, -1, -1, -1, 10, 11, -1, -1, -1, -1]
    drill = jaxmarl_spread(2, 2)
    raw, _ = drill.__class__.__mro__[1].get_obs(drill, drill.reset(jax.random.PRNGKey(0))[1]), None
    obs, _ = drill.reset(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(obs["agent_0"][index >= 0], raw["agent_0"])
    assert np.all(obs["agent_0"][index < 0] == 0) and jaxmarl_spread(4, 4).observation_space("agent_0").shape == (24,)
    pz_obs, _ = pettingzoo_spread(N=2).reset(seed=0)
    assert pz_obs["agent_1"].shape == (24,) and np.all(pz_obs["agent_1"][index < 0] == 0)
