"""Worlds sharded over the processes of a `torchrun` job: one process (rank) per GPU of a host,
each stepping its own Simulation on `cuda:{local_rank}` (or the CPU, with gloo) over its share of
the worlds; PPO updates are averaged over the ranks by torch.distributed (rsl-rl's multi-GPU mode,
see `mjsponge.envs.rsl_rl.DistributedRunner`). Needs torch.

    info = distributed.init()                                  # nccl on CUDA, gloo on the CPU
    env = distributed.make_env("Squeeze-v0", num_envs=16384, seed=0, array_backend="torch")
    env.shard   # Shard(first=4096, count=4096, total=16384) on rank 1 of 4

Seeds follow the global world index: world k is seeded with seed + k whatever the number of
ranks, so its material draws (its own generator) are the same on 1 GPU or 8.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Optional

import torch
import torch.distributed as dist


@dataclasses.dataclass(frozen=True)
class RankInfo:
  """Where this process stands in the job. device: its torch/Warp device name ("cuda:k", "cpu")."""

  rank: int
  world_size: int
  local_rank: int
  device: str

  @property
  def main(self) -> bool:
    """Rank 0: the one process that logs and writes checkpoints."""
    return self.rank == 0


@dataclasses.dataclass(frozen=True)
class Shard:
  """The worlds of one rank: global indices first .. first + count - 1 of total."""

  first: int
  count: int
  total: int


def _env_int(name: str, default: int) -> int:
  v = os.environ.get(name)
  if v is None or v == "":
    return default
  try:
    return int(v)
  except ValueError:
    raise ValueError(f"environment variable {name}={v!r} is not an integer") from None


def _cuda_available() -> bool:
  import warp as wp  # pylint: disable=import-outside-toplevel

  return wp.is_cuda_available()


def rank_info(device: Optional[str] = None) -> RankInfo:
  """This process's rank, world size, local rank and device.

  From torch.distributed once initialised, else from torchrun's variables (RANK, WORLD_SIZE,
  LOCAL_RANK; a plain `python` run is rank 0 of 1). device: None (CUDA if present, else the CPU),
  "cpu", "cuda" (-> "cuda:{local_rank}") or "cuda:k" (only k = local_rank in a job of several
  ranks: each rank owns one GPU).
  """
  if dist.is_available() and dist.is_initialized():
    rank, world = dist.get_rank(), dist.get_world_size()
  else:
    rank, world = _env_int("RANK", 0), _env_int("WORLD_SIZE", 1)
  local = _env_int("LOCAL_RANK", rank if world > 1 else 0)
  if not 0 <= rank < world or not 0 <= local < world:
    raise ValueError(f"rank {rank} / local rank {local} out of range for world size {world}")
  if device is None:
    device = "cuda" if _cuda_available() else "cpu"
  device = str(device)
  if device == "cuda":
    device = f"cuda:{local}"
  elif device.startswith("cuda:"):
    if world > 1 and device != f"cuda:{local}":
      raise ValueError(f"rank {rank} (local rank {local}) of {world} must use cuda:{local}, not {device}: "
                       "give device='cuda' and let each rank take its own GPU")
  elif device != "cpu":
    raise ValueError(f"device must be None, 'cpu', 'cuda' or 'cuda:k', got {device!r}")
  return RankInfo(rank, world, local, device)


def shard(num_envs: int, rank: int, world_size: int) -> tuple:
  """(first world, count) of `rank`: num_envs split as evenly as possible, the first
  num_envs % world_size ranks one world more (10 over 3 ranks: 4, 3, 3)."""
  num_envs, rank, world_size = int(num_envs), int(rank), int(world_size)
  if world_size < 1 or not 0 <= rank < world_size:
    raise ValueError(f"rank {rank} out of range for world size {world_size}")
  if num_envs < world_size:
    raise ValueError(f"{num_envs} worlds cannot be shared by {world_size} ranks: each rank needs at least one")
  base, extra = divmod(num_envs, world_size)
  return rank * base + min(rank, extra), base + (1 if rank < extra else 0)


def init(device: Optional[str] = None, backend: Optional[str] = None) -> RankInfo:
  """Joins the torchrun job (a no-op for a single process) and makes the rank's device current
  for torch and Warp. backend: None (nccl on CUDA, gloo on the CPU), or a torch.distributed one."""
  info = rank_info(device)
  import warp as wp  # pylint: disable=import-outside-toplevel

  if info.device.startswith("cuda"):
    torch.cuda.set_device(info.local_rank)
  wp.set_device(info.device)
  if info.world_size > 1 and not dist.is_initialized():
    backend = backend or ("nccl" if info.device.startswith("cuda") else "gloo")
    kw = {"device_id": torch.device(info.device)} if backend == "nccl" else {}
    dist.init_process_group(backend=backend, rank=info.rank, world_size=info.world_size, **kw)
  return info


def distributed() -> bool:
  """Whether this process is one of several ranks of an initialised job."""
  return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


def barrier():
  """Waits for every rank (a no-op for a single process)."""
  if distributed():
    dist.barrier()


def all_sum(values, device: str) -> list:
  """The sums over the ranks of a list of floats (float64; the values themselves for one process)."""
  if not distributed():
    return [float(v) for v in values]
  t = torch.tensor([float(v) for v in values], dtype=torch.float64, device=device)
  dist.all_reduce(t, op=dist.ReduceOp.SUM)
  return t.tolist()


def close():
  """Leaves the job (destroys the process group, if any)."""
  if dist.is_available() and dist.is_initialized():
    dist.destroy_process_group()


def make_env(task="Lift-v0", num_envs: int = 1, seed: Optional[int] = 0, device: Optional[str] = None, **kwargs):
  """This rank's `SpongeVectorEnv`: its share of the num_envs worlds (num_envs is the job's
  total), on its device, reset with world k of the job seeded seed + k (seed None: unseeded).
  The env's `num_envs` is the rank's batch; `env.shard` says which worlds they are."""
  from .vector import SpongeVectorEnv  # pylint: disable=import-outside-toplevel

  info = rank_info(device)
  first, count = shard(num_envs, info.rank, info.world_size)
  env = SpongeVectorEnv(task, num_envs=count, device=info.device, **kwargs)
  env.shard = Shard(first, count, int(num_envs))
  env.reset(seed=None if seed is None else int(seed) + first)
  return env
