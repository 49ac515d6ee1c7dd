"""Data-parallel training across processes (``torchrun``): the process group, the shard of each
global batch a rank trains on, and the few collectives the training loop needs.

``artic train`` run under ``torchrun --nproc_per_node N`` (which sets ``RANK``, ``WORLD_SIZE``,
``LOCAL_RANK``, ``MASTER_ADDR``, ``MASTER_PORT``) trains one model with
``torch.nn.parallel.DistributedDataParallel``: backend gloo on CPU, NCCL on GPUs (rank r on
``cuda:LOCAL_RANK``). Without those variables (or with ``WORLD_SIZE=1``) nothing here does
anything and training is the one-process loop.

The split is DistributedSampler's, applied per global batch: every rank draws the same seeded
permutation of the training pieces (chunks of utterances for the sequence networks, frames
for the frame networks); global batch k is pieces [k W B, (k + 1) W B) of it (W ranks, B the
per-rank ``batch_size``) and rank r takes every W-th of them starting at r. So W processes
with batch B see exactly the batches of one process with batch W B, and with the loss
normalised by the global count (:func:`all_sum`) their averaged gradients are that
process's gradients, to float summation order. A rank whose share of the last, short batch
is empty steps on a zero loss (its gradients are zero; DDP still needs every rank in the
all-reduce).
"""

from __future__ import annotations

import datetime
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Context:
    """Where this process stands: rank of world_size (1 = not distributed)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Rank 0: the one process that logs and writes the checkpoint and the model folder."""
        return self.rank == 0


SINGLE = Context()


def from_environment() -> Context:
    """The Context torchrun's variables describe (SINGLE without them)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return SINGLE
    return Context(int(os.environ["RANK"]), world, int(os.environ.get("LOCAL_RANK", "0")))


def setup(device: str = "auto") -> tuple[Context, torch.device]:
    """Join the process group torchrun's variables describe (once per process) and pick this
    rank's device: ``cuda:LOCAL_RANK`` with NCCL where CUDA is asked for or ("auto") present,
    else the CPU with gloo. One process: (SINGLE, the device ``device`` names)."""
    ctx = from_environment()
    cuda = device.startswith("cuda") or (device == "auto" and torch.cuda.is_available())
    if not ctx.distributed:
        return ctx, torch.device(("cuda" if cuda else "cpu") if device == "auto" else device)
    if not dist.is_initialized():
        # long timeout: the other ranks wait while rank 0 pre-trains a DBN or validates
        dist.init_process_group("nccl" if cuda else "gloo", timeout=datetime.timedelta(hours=24))
    if cuda:
        torch.cuda.set_device(ctx.local_rank)
        return ctx, torch.device(f"cuda:{ctx.local_rank}")
    return ctx, torch.device("cpu")


def shard(items: list, ctx: Context) -> list:
    """This rank's share of one global batch: items[rank::world_size]."""
    return items[ctx.rank :: ctx.world_size] if ctx.distributed else items


def all_sum(values: list[float], ctx: Context, device=None) -> list[float]:
    """The element-wise sum of ``values`` over all ranks (float64; the values themselves alone)."""
    if not ctx.distributed:
        return [float(v) for v in values]
    t = torch.tensor(values, dtype=torch.float64, device=device or _collective_device())
    dist.all_reduce(t)
    return [float(v) for v in t.cpu()]


def from_main(value: float, ctx: Context) -> float:
    """Rank 0's ``value`` on every rank (the validation score and the stop decision, so that
    all ranks stop at the same epoch)."""
    if not ctx.distributed:
        return float(value)
    t = torch.tensor([float(value)], dtype=torch.float64, device=_collective_device())
    dist.broadcast(t, 0)
    return float(t.item())


def barrier(ctx: Context) -> None:
    if ctx.distributed:
        dist.barrier()


def wrap(net: torch.nn.Module, ctx: Context, device: torch.device) -> torch.nn.Module:
    """net as DistributedDataParallel when distributed (gradients averaged over ranks in
    backward), else net itself. Ranks start from rank 0's weights (DDP broadcasts them)."""
    if not ctx.distributed:
        return net
    from torch.nn.parallel import DistributedDataParallel

    ids = [device.index] if device.type == "cuda" else None
    return DistributedDataParallel(net, device_ids=ids)


def _collective_device() -> torch.device:
    return torch.device("cuda", torch.cuda.current_device()) if dist.get_backend() == "nccl" else torch.device("cpu")


def shutdown(ctx: Context) -> None:
    """Leave the process group (end of a distributed run)."""
    if ctx.distributed and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()
