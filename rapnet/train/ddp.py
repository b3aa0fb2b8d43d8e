"""Several processes with ``torchrun`` (DDP): setup, rank queries, teardown.

``torchrun --nproc_per_node=N train/train.py --config C`` sets ``RANK``, ``WORLD_SIZE``
and ``LOCAL_RANK``; each process then trains on its own data stream (seeded by rank),
gradients are averaged by DistributedDataParallel, and rank 0 alone writes checkpoints,
logs and validation. CPU processes use the gloo backend, CUDA ones nccl.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch

__all__ = ["DistInfo", "setup_distributed", "cleanup_distributed", "resolve_device"]


@dataclass(frozen=True)
class DistInfo:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def resolve_device(name: str, local_rank: int = 0) -> torch.device:
    """``auto`` -> the process's CUDA device when present, else CPU."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        name = f"cuda:{local_rank}"
    return torch.device(name)


def setup_distributed(device: torch.device) -> DistInfo:
    """Join the process group when launched by torchrun; a no-op for one process."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo()
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")
    if device.type == "cuda":
        torch.cuda.set_device(device)
    return DistInfo(dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", "0")))


def cleanup_distributed(info: DistInfo) -> None:
    """Leave the process group, every rank together.

    Rank 0 writes the final weights and the curves after the last step while the others are
    done; a rank that tore down gloo then and exited aborted now and then ("terminate called
    without an active exception", about 1 run in 6 here), so the ranks meet at a barrier
    first. If a rank failed instead, torchrun stops the others."""
    if info.enabled:
        import torch.distributed as dist

        if dist.is_initialized():
            dist.barrier()
            dist.destroy_process_group()
