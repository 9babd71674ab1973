"""The vector env as rsl-rl-lib's `VecEnv` (rsl-rl-lib 5.x: TensorDict observations), and a PPO
configuration for `rsl_rl.runners.OnPolicyRunner`. Needs torch and rsl-rl-lib (mjsponge[train])."""

from __future__ import annotations

import copy
import os

import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict

from .vector import SpongeVectorEnv

PPO_CFG = {
  "num_steps_per_env": 24,
  "save_interval": 50,
  "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
  "algorithm": {
    "class_name": "PPO", "num_learning_epochs": 5, "num_mini_batches": 4, "clip_param": 0.2, "gamma": 0.99, "lam": 0.95,
    "value_loss_coef": 1.0, "entropy_coef": 0.005, "learning_rate": 1e-3, "max_grad_norm": 1.0, "schedule": "adaptive",
    "desired_kl": 0.01,
  },
  "actor": {"class_name": "MLPModel", "hidden_dims": [128, 128], "activation": "elu", "obs_normalization": True,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.6}},
  "critic": {"class_name": "MLPModel", "hidden_dims": [128, 128], "activation": "elu", "obs_normalization": True},
}


def ppo_config(**overrides) -> dict:
  """A deep copy of PPO_CFG with top-level keys replaced."""
  cfg = copy.deepcopy(PPO_CFG)
  cfg.update(overrides)
  return cfg


class RslRlVecEnv(VecEnv):
  """rsl-rl's view of a `SpongeVectorEnv` (made with array_backend="torch").

  Observations are the group "policy"; `dones` = terminated | truncated, `extras["time_outs"]` =
  truncated (PPO bootstraps those). Finished episodes' returns and lengths are kept in
  `finished` (a list of (return, length)) for learning curves; `extras["log"]` has their means.
  """

  def __init__(self, env: SpongeVectorEnv):
    if env.array_backend != "torch":
      raise ValueError("make the SpongeVectorEnv with array_backend='torch'")
    self.env = env
    self.num_envs = env.num_envs
    self.num_actions = env.nact
    self.max_episode_length = env.max_episode_steps
    self.device = str(wp_device(env))
    self.cfg = {"task": env.task.name, "num_envs": env.num_envs, "decimation": env.decimation,
                "max_episode_steps": env.max_episode_steps}
    self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
    self.finished = []
    obs, _ = env.reset()
    self._obs = obs.clone()

  def get_observations(self) -> TensorDict:
    return TensorDict({"policy": self._obs.clone()}, batch_size=[self.num_envs], device=self.device)

  def step(self, actions: torch.Tensor):
    obs, reward, terminated, truncated, info = self.env.step(actions.clamp(-1.0, 1.0))
    self._obs = obs.clone()  # the env's tensor is overwritten by the next step
    dones = terminated | truncated
    self.episode_length_buf += 1
    self.episode_length_buf[dones] = 0
    extras = {"time_outs": truncated.clone()}
    if "episode" in info:
      m = info["_episode"]
      r, n = info["episode"]["r"][m], info["episode"]["l"][m]
      self.finished.extend(zip(r.tolist(), n.tolist()))
      extras["log"] = {"/episode/return": float(r.mean()), "/episode/length": float(n.mean()),
                       "/episode/diverged": float(info["diverged"][m].mean())}
    return self.get_observations(), reward.clone(), dones.to(torch.long), extras


def wp_device(env: SpongeVectorEnv) -> str:
  """The torch device name of the env's Warp device."""
  return "cpu" if not env.device.is_cuda else f"cuda:{env.device.ordinal}"


class DistributedRunner(OnPolicyRunner):
  """rsl-rl's OnPolicyRunner whose multi-GPU mode runs in the process group that
  `mjsponge.envs.distributed.init()` opened: nccl on CUDA and also gloo on the CPU.

  rsl-rl switches its mode on from WORLD_SIZE > 1, but then insists on device "cuda:{LOCAL_RANK}"
  and opens an nccl group itself (which fails once one is open, and on a CPU). This sets the same
  `cfg["multi_gpu"]` and rank attributes from the open group instead; PPO then broadcasts rank 0's
  parameters at each `learn`, averages the gradients and the KL of every mini-batch over the
  ranks (all_reduce) and takes rank 0's adaptive learning rate; its observation normalisers
  average their statistics over the ranks; its logger writes from rank 0 only. A single process
  runs as the plain runner.
  """

  def _configure_multi_gpu(self) -> None:
    from . import distributed  # pylint: disable=import-outside-toplevel

    if not distributed.distributed():
      if int(os.environ.get("WORLD_SIZE", "1") or 1) > 1:
        raise RuntimeError("a torchrun job: call mjsponge.envs.distributed.init() before making the runner")
      self.gpu_world_size, self.gpu_local_rank, self.gpu_global_rank = 1, 0, 0
      self.is_distributed = False
      self.cfg["multi_gpu"] = None
      return
    info = distributed.rank_info(self.device)
    if str(self.device) != info.device:
      raise ValueError(f"rank {info.rank}: runner device {self.device} is not the rank's device {info.device}")
    self.gpu_world_size, self.gpu_local_rank, self.gpu_global_rank = info.world_size, info.local_rank, info.rank
    self.is_distributed = True
    self.cfg["multi_gpu"] = {"global_rank": info.rank, "local_rank": info.local_rank, "world_size": info.world_size}
