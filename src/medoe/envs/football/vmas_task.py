"""The ``vmas`` backend's task as the host-stepped loop needs it: ``FootballTask`` with the simulator
(``make_vec``: ``vmas_backend.FootballVecEnv``) and its arrays (torch tensors, ``envs.arrays``). torch and vmas
are imported only when a simulator is made."""

from __future__ import annotations

from .config import FootballTask


class VmasFootballTask(FootballTask):
    host = True                 # stepped from Python (the runner's "Host" environment kind)
    batch_name = "one vmas world"

    def make_vec(self, num_envs: int, device: str = "cpu", seed: int = 0):
        """The batched simulator: ``num_envs`` environments in one vmas world (see ``vmas_backend``)."""
        from .vmas_backend import FootballVecEnv
        return FootballVecEnv(self, num_envs, device=device, seed=seed)

    def arrays(self, device: str):
        """torch tensors on ``device`` (cpu, gpu, auto), the simulator's arrays."""
        from ..arrays import TorchArrays, torch_device
        return TorchArrays(torch_device(device))
