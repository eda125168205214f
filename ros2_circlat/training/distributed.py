# Copyright 2026 ros2_circlat maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Data-parallel training on an existing engine: ``torchrun`` and DistributedDataParallel.

``torchrun --nproc_per_node N -m ros2_circlat.cli train --config C`` starts N processes; each reads
the ``RANK``/``WORLD_SIZE``/``LOCAL_RANK`` variables torchrun sets, joins one process group (gloo on
CPUs, NCCL on GPUs, one GPU per local rank), samples its own pairs and averages gradients with the
others through :class:`torch.nn.parallel.DistributedDataParallel`. Rank 0 alone logs, validates and
writes checkpoints. Without torchrun (``WORLD_SIZE`` unset or 1) nothing here does anything.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

from ..errors import CirclatError

SEED_STRIDE = 1_000_003  # rank r samples pairs from seed + r * SEED_STRIDE (rank 0: the single-process stream)


@dataclass(frozen=True)
class Ranks:
    rank: int = 0
    world: int = 1
    device: str = "cpu"

    @property
    def main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world > 1


def setup(device: str) -> Ranks:
    """Join torchrun's process group if there is one: -> this process's rank, world size and device."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Ranks(0, 1, device)
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if device.startswith("cuda"):
        if torch.cuda.device_count() <= local:
            raise CirclatError(
                f"device cuda: local rank {local} has no GPU ({torch.cuda.device_count()} visible); "
                "start as many processes per node as there are GPUs, or use device: cpu."
            )
        device = f"cuda:{local}"
        torch.cuda.set_device(device)
    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.startswith("cuda") else "gloo")
    return Ranks(dist.get_rank(), dist.get_world_size(), device)


def from_main(values: list[float], ranks: Ranks) -> list[float]:
    """Rank 0's values on every rank (the schedule's progress and the stop decision, so that no rank
    follows its own clock)."""
    if not ranks.distributed:
        return values
    t = torch.tensor(values, dtype=torch.float64)
    dist.broadcast(t, 0)
    return t.tolist()


def weights_digest(module: torch.nn.Module) -> str:
    """SHA-256 over every parameter and buffer, in state-dict order."""
    h = hashlib.sha256()
    for k, v in module.state_dict().items():
        h.update(k.encode())
        h.update(v.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def check_identical(module: torch.nn.Module, ranks: Ranks) -> list[str]:
    """Every rank's :func:`weights_digest`, gathered on all ranks; raises if any rank differs (data
    parallelism must leave one model, not N). BatchNorm's running statistics are first taken from rank
    0 (each rank updated them from its own last batch; rank 0's are the ones the checkpoint holds), so
    the check is on the parameters, which only the averaged gradients may change."""
    if not ranks.distributed:
        return [weights_digest(module)]
    for b in module.buffers():
        dist.broadcast(b, 0)
    mine = weights_digest(module)
    got: list = [None] * ranks.world
    dist.all_gather_object(got, mine)
    if len(set(got)) != 1:
        raise CirclatError(f"ranks hold different weights after training: {got}.")
    return got


def shutdown(ranks: Ranks) -> None:
    if ranks.distributed and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()
