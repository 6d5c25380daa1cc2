"""Typed configs: YAML loading, dotted overrides, and errors that name the key, the value and what is allowed."""

from pathlib import Path

import pytest

from medoe.core.config import ConfigError, apply_overrides, dump_yaml, from_dict, yaml_load
from medoe.train.config import TrainConfig, load_config, population

ROOT = Path(__file__).resolve().parents[1]
IPPO = ROOT / "configs/chainball/ippo.yaml"


def test_every_shipped_config_loads():
    from medoe.curriculum import load_curriculum
    from medoe.studies.identify import candidates, load_spec
    for path in sorted((ROOT / "configs").rglob("*.yaml")):
        if "curriculum" in path.stem:
            cfg, _ = load_curriculum(path)
        elif path.stem == "identify":
            spec, base = load_spec(path)
            assert candidates(spec) and (base / spec.curriculum).is_file()
            continue
        else:
            cfg = load_config(path)
        assert cfg.name


def test_overrides_reach_nested_fields_and_parse_values():
    cfg = load_config(IPPO, ["algo.lr_actor=0.01", "seeds=16", "algo.actor.kind=mlp", "algo.actor.hidden=[32, 16]",
                             "env.spawn=5", "eval.greedy=true", "algo.ent_coef=1e-3", "log.progress=off"])
    assert cfg.algo.lr_actor == 0.01 and cfg.seeds == 16 and cfg.algo.actor.hidden == [32, 16]
    assert cfg.env.spawn == 5 and cfg.eval.greedy is True and cfg.algo.ent_coef == 0.001
    assert cfg.log.progress == "off"
    assert cfg.name == "chainball-ippo"


def test_resolved_config_round_trips():
    cfg = load_config(IPPO, ["env.id=chainball-11-att", "sweep={algo.lr_actor: [0.01, 0.02]}"])
    again = from_dict(TrainConfig, yaml_load(dump_yaml(cfg)))
    assert again == cfg
    assert again.env.roles == [2, 3]


@pytest.mark.parametrize("override,message", [
    ("algo.lr_actr=0.01", r"algo.lr_actr: unknown key; allowed keys in algo: .*lr_actor"),
    ("algo.lr_actor=fast", r"algo.lr_actor: got 'fast'; expected a number > 0"),
    ("algo.lr_actor=-1", r"algo.lr_actor: got -1; expected a number > 0"),
    ("algo.gamma=1.5", r"algo.gamma: got 1.5; expected a number >= 0 and <= 1"),
    ("seeds=0", r"seeds: got 0; expected an integer >= 1"),
    ("seeds=2.5", r"seeds: got 2.5; expected an integer >= 1"),
    ("algo.name=vdn", r"algo.name: got 'vdn'; expected one of ippo, mappo, qmix"),
    ("algo.normalize_advantages=maybe", r"algo.normalize_advantages: got 'maybe'; expected true or false"),
    ("algo.activation=gelu", r"algo.activation: got 'gelu'; expected one of 'relu', 'tanh'"),
    ("algo.anneal_lr=cosine", r"algo.anneal_lr: got 'cosine'; expected one of false, 'linear'"),
    ("algo.advantage_norm=global", r"algo.advantage_norm: got 'global'; expected one of 'batch', 'minibatch'"),
    ("algo.n_minibatches=3", r"algo.n_minibatches: got 3; expected a divisor of n_envs \* n_steps = 32"),
    ("env.id=starcraft", r"env.id: got 'starcraft'; expected one of chainball-11"),
    ("env.terminal_states=[6]", r"env.spawn: 6 is listed in terminal_states"),
    ("sweep={algo.bogus: [1, 2]}", r"sweep.algo.bogus: unknown field; allowed: the per-run hyperparameters algo.lr_actor"),
    ("sweep={algo.lr_actor: [0.1, -2]}", r"sweep.algo.lr_actor\[1\]: got -2; expected a number > 0"),
    ("algo.actor.hidden=[0]", r"algo.actor.hidden: got \[0\]; expected positive layer sizes"),
    ("eval=3", r"eval: got 3; expected a mapping"),
])
def test_bad_values_fail_with_the_key_the_value_and_what_is_allowed(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(IPPO, [override])


def test_malformed_overrides_and_files():
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        apply_overrides({}, ["seeds"])
    with pytest.raises(ConfigError, match="seeds is a value, not a section"):
        apply_overrides({"seeds": 1}, ["seeds.x=1"])
    with pytest.raises(ConfigError, match="does not exist"):
        load_config("no/such/file.yaml")


def test_population_crosses_sweep_and_seeds():
    cfg = load_config(IPPO, ["seeds=3", "seed=10", "sweep={algo.lr_actor: [0.1, 0.2], algo.ent_coef: [0.0, 0.01]}"])
    runs = population(cfg)
    assert len(runs) == 12
    assert [r.seed for r in runs[:3]] == [10, 11, 12]
    assert runs[0].hyper == {"lr_actor": 0.1, "ent_coef": 0.0} and runs[-1].hyper == {"lr_actor": 0.2, "ent_coef": 0.01}
    assert [r.name for r in runs[:2]] == ["run-000", "run-001"]


def test_yaml_one_point_one_pitfalls_are_avoided():
    assert yaml_load("a: off\nb: 1e-3\nc: no") == {"a": "off", "b": 0.001, "c": "no"}


def test_a_field_added_later_leaves_old_hashes_alone_at_its_default():
    import dataclasses
    from medoe.core.config import config_hash, param

    @dataclasses.dataclass
    class Before:
        lr: float = param(0.1)

    @dataclasses.dataclass
    class After:
        lr: float = param(0.1)
        activation: str = param("relu", added="0.2")

    assert config_hash(After()) == config_hash(Before())              # zoo teams and stages keep their hashes
    assert config_hash({"algo": After()}) == config_hash({"algo": Before()})
    assert config_hash(After(activation="tanh")) != config_hash(Before())


def test_an_algorithm_that_cannot_learn_on_the_env_is_refused_by_its_config():
    """A table needs one-hot inputs (``PPOConfig.check_env``): refused when the config loads where the env's config
    says its spaces (Overcooked), else when the algorithm is built for the env (football: its factory picks a
    backend), in the same one line naming the field and the env."""
    from medoe.algos import make_algo
    from medoe.envs.build import build_env
    with pytest.raises(ConfigError, match=r"^algo\.critic\.kind: got 'tabular' but overcooked's state is not "
                                          r"one-hot; expected 'mlp'$"):
        load_config(ROOT / "configs/overcooked/mappo.yaml", ["algo.critic.kind=tabular"])
    with pytest.raises(ConfigError, match=r"^algo\.actor\.kind: got 'tabular' but overcooked's observation is not "
                                          r"one-hot; expected 'mlp'$"):
        load_config(ROOT / "configs/overcooked/ippo.yaml", ["algo.actor.kind=tabular"])
    load_config(IPPO, ["algo.name=mappo"])             # Chainball's state is one-hot: tables on it load
    football = load_config(ROOT / "configs/football/ippo.yaml", ["algo.critic.kind=tabular"])
    with pytest.raises(ConfigError, match=r"^algo\.critic\.kind: got 'tabular' but football's observation is not "
                                          r"one-hot; expected 'mlp'$"):
        make_algo(football.algo, build_env(football))
