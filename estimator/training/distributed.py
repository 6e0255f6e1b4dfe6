"""Training under ``torchrun``: one process per device, each its share of every batch.

torchrun starts the processes (ranks) with RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR and
MASTER_PORT in their environment. `setup` joins them in one process group (nccl on CUDA,
where each rank takes cuda:LOCAL_RANK; gloo on the CPU); without torchrun it is one process
and nothing changes. Rank 0 is the writer: it extracts the features first (`writer_first`),
writes the curves, the checkpoint and the model directory, and shows the progress bars.
"""

from __future__ import annotations

import contextlib
import datetime
import os
from collections.abc import Iterator
from dataclasses import dataclass

import torch
import torch.distributed as dist

from estimator.device import resolve_device

# Rank 0 extracts the features while the others wait at a barrier: long on a large dataset,
# so the group's timeout (30 min by default) is raised.
TIMEOUT = datetime.timedelta(hours=12)


@dataclass(frozen=True)
class Ranks:
    """This process's place among the training's: `rank` of `world` processes, on `device`."""

    rank: int
    world: int
    device: torch.device

    @property
    def writer(self) -> bool:
        """Whether this process writes files and shows progress (rank 0)."""
        return self.rank == 0


def launched() -> bool:
    """Whether torchrun started this process as one of several."""
    return int(os.environ.get("WORLD_SIZE", "1")) > 1


def setup(device: str | torch.device = "auto") -> Ranks:
    """The device this process trains on and its rank, joining the process group when torchrun
    started several (once: later calls reuse it). Under torchrun a CUDA device is
    cuda:LOCAL_RANK; a spelled-out cuda:N is kept. RuntimeError as `resolve_device`."""
    dev = resolve_device(device)
    if dev.type == "cuda" and dev.index is None:
        # with its index: tensors report cuda:0, and device comparisons must agree
        local = int(os.environ.get("LOCAL_RANK", "0")) if launched() else None
        dev = torch.device("cuda", local if local is not None else torch.cuda.current_device())
    if not launched():
        return Ranks(0, 1, dev)
    if dev.type == "cuda":
        torch.cuda.set_device(dev)
    if not dist.is_initialized():
        backend = "nccl" if dev.type == "cuda" else "gloo"
        dist.init_process_group(backend, timeout=TIMEOUT)
    return Ranks(dist.get_rank(), dist.get_world_size(), dev)


def current() -> tuple[int, int]:
    """(rank, world size) of the process group, (0, 1) without one."""
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def is_writer() -> bool:
    """Whether this process is the one that writes (rank 0, or the only one)."""
    return current()[0] == 0


def shutdown() -> None:
    """Leave the process group, if this process joined one."""
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


@contextlib.contextmanager
def writer_first() -> Iterator[None]:
    """The block runs on rank 0 first, then on the others: what rank 0 wrote (the feature
    cache) the others read."""
    rank, world = current()
    if world > 1 and rank != 0:
        dist.barrier()
    yield
    if world > 1 and rank == 0:
        dist.barrier()


def from_writer(obj: object) -> object:
    """Rank 0's `obj` on every rank (itself without a group): decisions every rank must make
    alike (the validation MAE behind the schedule and early stopping)."""
    if current()[1] == 1:
        return obj
    box = [obj]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def summed(values: list[float], device: torch.device) -> list[float]:
    """`values` summed over the ranks (themselves without a group), in float64."""
    if current()[1] == 1:
        return values
    t = torch.tensor(values, dtype=torch.float64, device=device)
    dist.all_reduce(t)
    return t.tolist()


def share(idx: torch.Tensor) -> torch.Tensor:
    """This rank's contiguous share of a global batch's rows (all of them without a group);
    shares differ by at most one row."""
    rank, world = current()
    return idx if world == 1 else torch.tensor_split(idx, world)[rank]
