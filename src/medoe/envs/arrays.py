"""The arrays a host-stepped environment speaks, and their way to and from JAX: torch tensors (VMAS football's vmas
backend, on the CPU or a GPU, exchanged through DLPack: shared memory when both sit on the same device) and numpy
arrays (PettingZoo). torch is imported only when a torch array is used."""

from __future__ import annotations

import numpy as np


def torch_device(device: str) -> "torch.device":
    """``cpu``, ``gpu`` (CUDA, which must be there) or ``auto`` (CUDA where torch has it)."""
    import torch
    if device == "cpu":
        return torch.device("cpu")
    if device == "gpu":
        if not torch.cuda.is_available():
            from ..core.config import ConfigError
            raise ConfigError("device: got 'gpu' but torch finds no CUDA device for vmas; expected 'cpu' or "
                              "'auto' (install a CUDA build of torch to run vmas on a GPU)")
        return torch.device("cuda")
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


# ---- DLPack ------------------------------------------------------------------------------------------------------
def to_jax(tensor: "torch.Tensor", device=None):
    """A torch tensor as a JAX array on ``device`` (JAX's default if None): shared memory when the tensor is
    already on that device, a copy otherwise."""
    import jax
    import jax.dlpack
    import torch
    t = tensor.detach()
    if t.dtype == torch.bool:
        t = t.to(torch.uint8)
    if not t.is_contiguous():
        t = t.contiguous()
    x = jax.dlpack.from_dlpack(t)
    if device is not None and device not in x.devices():
        x = jax.device_put(x, device)
    return x


def to_torch(array, device: "torch.device"):
    """A JAX array as a torch tensor on ``device``: shared memory when it is on the same device, a copy
    otherwise."""
    import torch
    platform = next(iter(array.devices())).platform
    same = (platform == "cpu" and device.type == "cpu") or (platform == "gpu" and device.type == "cuda")
    if same:
        return torch.from_dlpack(array)
    return torch.from_numpy(np.asarray(array)).to(device)


class TorchArrays:
    """Torch tensors on ``device`` (a torch.device)."""

    def __init__(self, device):
        import torch
        self.torch, self.device = torch, device

    def to_jax(self, tensor, shape, jax_device):
        return to_jax(tensor.reshape(shape), jax_device)

    def from_jax(self, array, n_agents: int):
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
