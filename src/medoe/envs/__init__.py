"""Environments: JAX-native batched environments behind one contract (see ``base``)."""

from .base import JaxEnv, StepInfo
from .registry import EnvConfig, describe, env_config, env_ids, export_table, make_env

__all__ = ["JaxEnv", "StepInfo", "EnvConfig", "describe", "env_config", "env_ids", "export_table", "make_env"]
