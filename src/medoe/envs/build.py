"""The environment a training config names: ``build_env``."""

from __future__ import annotations

from ..core.config import ConfigError
from .host import host_task, is_host_env
from .registry import make_env


def build_env(cfg):
    """The environment of run config ``cfg`` (its ``env``), zero-padded where ``obs_pad_to`` declares it: a JAX
    environment (``envs.base.JaxEnv``: VMAS football included), or a host environment's task (VMAS football's
    vmas backend, PettingZoo; it pads its own observations)."""
    if is_host_env(cfg.env):
        return host_task(cfg)
    env = make_env(cfg.env)
    if cfg.obs_pad_to is not None:
        from .base import PaddedObs
        try:
            env = PaddedObs(env, cfg.obs_pad_to)
        except ValueError as err:
            raise ConfigError(str(err)) from None
    return env
