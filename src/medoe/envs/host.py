"""What the host stepper (``train.steppers.host``) needs of an environment it steps from Python: the task (agents,
spaces, ``make_vec``) and the array library its batched environments speak.

* VMAS football on its ``vmas`` backend: torch tensors (on the CPU or a GPU), exchanged with JAX through
  DLPack (the default ``jax`` backend is a JAX environment, not a host one);
* a PettingZoo ``ParallelEnv`` (``envs.pettingzoo_host``): numpy arrays.

``is_host_env(env_cfg)`` says whether a config's environment is one of them: the one answer, which
``registry.make_env`` (and so ``build.build_env``: which environment to build) and ``train.trainers.stepper_for``
(which stepper trains it) ask; ``task_of(env_cfg)`` (and ``host_task(cfg)`` for a run config) is its task; the
arrays are ``envs.arrays``'.
"""

from __future__ import annotations


def is_host_env(env_cfg) -> bool:
    """Stepped from Python: VMAS football on its vmas backend, and a PettingZoo environment by import path."""
    from .football import FootballConfig
    if isinstance(env_cfg, FootballConfig):
        return env_cfg.backend == "vmas"
    from .imported import ImportedEnvConfig, returns_parallel_env
    return isinstance(env_cfg, ImportedEnvConfig) and returns_parallel_env(env_cfg)


def task_of(env_cfg, obs_pad_to: int | None = None):
    """The task of a host environment's config: VMAS football's vmas backend (``football.vmas_task``) or a
    PettingZoo factory's (``pettingzoo_host.PettingZooTask``)."""
    from .football import FootballConfig
    if isinstance(env_cfg, FootballConfig):
        from .football.vmas_task import VmasFootballTask
        return VmasFootballTask(env_cfg, obs_pad_to)
    from .pettingzoo_host import PettingZooTask
    return PettingZooTask(env_cfg, obs_pad_to)


def host_task(cfg):
    """The task of a run config (``cfg.env``, padded to ``cfg.obs_pad_to``)."""
    return task_of(cfg.env, cfg.obs_pad_to)
