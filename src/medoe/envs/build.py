"""The environment a training config names: ``build_env``."""

from __future__ import annotations

from .registry import make_env


def build_env(cfg):
    """The environment of run config ``cfg`` (its ``env``), zero-padded where ``obs_pad_to`` declares it: a JAX
    environment (``envs.base.JaxEnv``: VMAS football included), or a host environment's task (VMAS football's
    vmas backend, PettingZoo; it pads its own observations). ``registry.make_env`` decides which."""
    return make_env(cfg.env, cfg.obs_pad_to)
