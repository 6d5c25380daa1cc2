"""The useful-arithmetic count behind ``medoe bench overcooked`` / ``football``'s FLOP-fraction lines."""

from pathlib import Path

from medoe.envs import env_config, make_env
from medoe.studies.flops import dense_flops, machine_limits, ppo_flops_per_update
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def test_dense_flops_counts_two_per_multiply_add():
    assert dense_flops([3, 4, 2]) == 2 * (3 * 4 + 4 * 2)


def test_overcooked_ippo_update_is_the_issues_7_7_gflop():
    cfg = load_config(ROOT / "configs" / "overcooked" / "ippo.yaml")
    env = make_env(env_config("overcooked"))
    work = ppo_flops_per_update(cfg.algo, env)
    # 512 env steps x 2 agents; actor 21-256-128-8 and critic 21-256-128-1; 1 rollout pass + 16 x (fwd + bwd)
    per_sample = dense_flops([21, 256, 128, 8]) + dense_flops([21, 256, 128, 1])
    assert work["flop_per_update"] == 512 * 2 * per_sample * (1 + 3 * 16)
    assert abs(work["flop_per_update"] / 1e9 - 7.77) < 0.01
    assert work["layer_shapes"][0] == (512, 21, 256)


def test_machine_limits_measure_a_positive_rate():
    limits = machine_limits([(64, 32, 16)], batch=2, large=1e9)
    assert limits["large_flop_per_s"] == 1e9 and limits["layer_flop_per_s"] > 0
