"""What the host-stepped loop (``host_runner``) needs of an environment it steps from Python: the task (agents,
spaces, ``make_vec``) and the array library its batched environments speak.

* VMAS football: torch tensors (on the CPU or a GPU), exchanged with JAX through DLPack;
* a PettingZoo ``ParallelEnv`` (``envs.pettingzoo_host``): numpy arrays.

``host_task(cfg)`` is the task of a host config (``trainers.is_host_config``).
"""

from __future__ import annotations

import numpy as np


def host_task(cfg):
    from .football import FootballConfig, FootballTask
    if isinstance(cfg.env, FootballConfig):
        return FootballTask(cfg.env, cfg.obs_pad_to)
    from .pettingzoo_host import PettingZooTask
    return PettingZooTask(cfg.env, cfg.obs_pad_to)


class TorchArrays:
    """Torch tensors on ``device`` (a torch.device)."""

    def __init__(self, device):
        import torch
        self.torch, self.device = torch, device

    def to_jax(self, tensor, shape, jax_device):
        from .football_vmas import to_jax
        return to_jax(tensor.reshape(shape), jax_device)

    def from_jax(self, array, n_agents: int):
        from .football_vmas import to_torch
        return to_torch(array, self.device).reshape(-1, n_agents)

    def stack(self, xs, axis: int = 0):
        return self.torch.stack(xs, dim=axis)

    def f32(self, x):
        return x.float()

    def ones_bool(self, n: int):
        return self.torch.ones(n, dtype=self.torch.bool, device=self.device)

    def zeros(self, n: int):
        return self.torch.zeros(n, device=self.device)

    def numpy(self, x) -> np.ndarray:
        return x.cpu().numpy()


class NumpyArrays:
    """numpy arrays in host memory."""
    device = "cpu (numpy)"

    def to_jax(self, array, shape, jax_device):
        import jax
        return jax.device_put(np.ascontiguousarray(np.asarray(array, np.float32).reshape(shape)), jax_device)

    def from_jax(self, array, n_agents: int):
        return np.asarray(array).reshape(-1, n_agents)

    def stack(self, xs, axis: int = 0):
        return np.stack(xs, axis=axis)

    def f32(self, x):
        return np.asarray(x, np.float32)

    def ones_bool(self, n: int):
        return np.ones(n, bool)

    def zeros(self, n: int):
        return np.zeros(n, np.float32)

    def numpy(self, x) -> np.ndarray:
        return np.asarray(x)
