"""VMAS football's task as the host-stepped loop needs it: ``football.FootballTask`` (agents, spaces, spawn
boxes) with the simulator (``make_vec``: ``football_vmas.FootballVecEnv``) and its arrays (torch tensors,
``envs.arrays``). torch and vmas are imported only when a simulator is made."""

from __future__ import annotations

from .football import FootballTask


class VmasFootballTask(FootballTask):
    batch_name = "one vmas world"

    def make_vec(self, num_envs: int, device: str = "cpu", seed: int = 0):
        """The batched simulator: ``num_envs`` environments in one vmas world (see ``football_vmas``)."""
        from .football_vmas import FootballVecEnv
        return FootballVecEnv(self, num_envs, device=device, seed=seed)

    def arrays(self, device: str):
        """torch tensors on ``device`` (cpu, gpu, auto), the simulator's arrays."""
        from .arrays import TorchArrays, torch_device
        return TorchArrays(torch_device(device))
