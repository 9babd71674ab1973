"""Env steps per second of one task over the ranks of a torchrun job: benchmarks/envs.py's
measurement (random actions in [-1, 1] from host arrays, randomisation "init", a warm-up of two
steps that also captures the CUDA graph) run by every rank on its own GPU over its share of the
worlds, the ranks started and stopped together by barriers.

  CUDA_VISIBLE_DEVICES=0,1 NCCL_NVLS_ENABLE=0 torchrun --standalone --nproc-per-node 2 \\
      benchmarks/multigpu.py --task Squeeze-v0 --nworld-per-rank 4096 --out squeeze_2.json
  torchrun --standalone --nproc-per-node 2 benchmarks/multigpu.py --device cpu --nworld-per-rank 2 \\
      --steps 3 --spacing 0.02 --out /tmp/cpu_2.json                            # gloo, the CPU path

Weak scaling: each rank steps --nworld-per-rank worlds. The job's rate is total worlds x steps /
the slowest rank's time; benchmarks/multigpu.sh compares it across GPU counts.
"""

import argparse
import json
import time

import numpy as np
import torch
import warp as wp

from mjsponge.envs import distributed


def main():
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--task", default="Squeeze-v0")
  p.add_argument("--nworld-per-rank", type=int, default=4096)
  p.add_argument("--steps", type=int, default=50)
  p.add_argument("--device", default=None, help="cuda (each rank its cuda:LOCAL_RANK) or cpu (gloo)")
  p.add_argument("--no-graph", action="store_true", help="launch eagerly instead of replaying the CUDA graph")
  p.add_argument("--spacing", type=float, default=None, help="sponge lattice spacing, m (the scene's default if unset)")
  p.add_argument("--out", required=True)
  args = p.parse_args()

  info = distributed.init(args.device)
  scene = {} if args.spacing is None else {"spacing": args.spacing}
  total = args.nworld_per_rank * info.world_size
  env = distributed.make_env(args.task, num_envs=total, seed=0, device=info.device, randomize="init", scene=scene)
  env.use_graph = not args.no_graph
  n = env.num_envs
  rng = np.random.default_rng(1000 + info.rank)
  acts = rng.uniform(-1, 1, (args.steps + 2, n, env.nact)).astype(np.float32)
  for a in acts[:2]:  # warm-up (and capture)
    env.step(a)
  wp.synchronize_device(env.device)
  distributed.barrier()
  t = time.perf_counter()
  for a in acts[2:]:
    env.step(a)
  wp.synchronize_device(env.device)
  dt = time.perf_counter() - t
  # per rank: [seconds, world-steps]; every rank gets every rank's figures
  rows = torch.zeros(info.world_size, 2, dtype=torch.float64, device=info.device)
  rows[info.rank] = torch.tensor([dt, n * args.steps], dtype=torch.float64)
  if distributed.distributed():
    torch.distributed.all_reduce(rows)
  rows = rows.cpu().numpy()
  if info.main:
    slowest = float(rows[:, 0].max())
    res = {
      "task": args.task, "gpus": info.world_size, "nworld_per_rank": args.nworld_per_rank, "nworld": total,
      "steps": args.steps, "graph": env.device.is_cuda and env.use_graph, "device": info.device,
      "name": env.device.name, "backend": torch.distributed.get_backend() if distributed.distributed() else None,
      "seconds": slowest, "env_steps_per_s": float(rows[:, 1].sum()) / slowest,
      "per_rank_env_steps_per_s": (rows[:, 1] / rows[:, 0]).tolist(),
      "particles": 0 if env.sim.water_model is None else env.sim.water_model.n, "nodes": env.sim.sponge_model.nnode,
    }
    print(json.dumps(res), flush=True)
    with open(args.out, "w") as f:
      json.dump(res, f, indent=1)
  distributed.close()


if __name__ == "__main__":
  main()
