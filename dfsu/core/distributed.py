"""Training on several processes (`torchrun`, PyTorch's DistributedDataParallel): this
process's rank among them, and what one of them does for all.

One process is the default and needs nothing of this: every helper is then the plain call.
Under `torchrun` (its `WORLD_SIZE`, `RANK` and rendezvous variables set), `init_from_env`
joins the process group, NCCL on GPUs and gloo on CPUs.
"""

from __future__ import annotations

import atexit
import os
from collections.abc import Callable, Iterable
from typing import Any, TypeVar, cast

import torch
import torch.distributed as dist

T = TypeVar("T")


def init_from_env() -> None:
    """Join the process group that `torchrun` describes (nothing for one process); it is
    left at the process's end if `leave` has not left it (a gloo group left standing
    aborted a process as it exited: "terminate called without an active exception")."""
    if int(os.environ.get("WORLD_SIZE", "1")) > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
        atexit.register(_destroy)


def leave() -> None:
    """Leave the process group once every process is done with it (nothing for one
    process): the processes meet, then each takes its group down. Without the meeting, a
    process that left first closed its connections under the other's last work, and the
    other aborted as it exited (one run in six, two processes on 2 cores)."""
    if dist.is_initialized():
        dist.barrier()
        _destroy()


def _destroy() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()


def rank() -> int:
    return dist.get_rank() if dist.is_initialized() else 0


def world_size() -> int:
    return dist.get_world_size() if dist.is_initialized() else 1


def barrier() -> None:
    if dist.is_initialized():
        dist.barrier()


def on_rank_zero(fn: Callable[[], T]) -> T:
    """`fn()` run by rank 0 alone (a write, a claim), its result or its exception given to
    every rank, so that all go on, or all stop with the same error."""
    if not dist.is_initialized():
        return fn()
    box: list[Any] = [None]
    if rank() == 0:
        try:
            box = [(True, fn())]
        except Exception as exc:  # every rank raises it below
            box = [(False, exc)]
    dist.broadcast_object_list(box, src=0)
    ok, value = box[0]
    if not ok:
        raise value
    return cast(T, value)


def mean_over_ranks(values: list[float]) -> list[float]:
    """Each value averaged over the ranks (each rank's epoch losses)."""
    if not dist.is_initialized():
        return values
    total = torch.tensor(values, dtype=torch.float64)
    dist.all_reduce(total)
    return (total / world_size()).tolist()


def check_same_on_every_rank(tensors: Iterable[torch.Tensor]) -> None:
    """Raise `RuntimeError` if the ranks' tensors differ (a checksum of each: its sum and its
    sum of squares), before rank 0 writes them as everyone's."""
    if not dist.is_initialized():
        return
    sums = torch.stack(
        [torch.stack([t.double().sum(), t.double().square().sum()]) for t in tensors]
    ).flatten()
    low, high = sums.clone(), sums.clone()
    dist.all_reduce(low, op=dist.ReduceOp.MIN)
    dist.all_reduce(high, op=dist.ReduceOp.MAX)
    if not torch.equal(low, high):
        raise RuntimeError("the processes' weights differ: their training went out of step")
