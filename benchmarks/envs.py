"""Environment steps per second of mjsponge tasks over nworld worlds, with and without the CUDA graph.

  python benchmarks/envs.py --out benchmarks/results/envs_gpu.json                  # GPU defaults
  python benchmarks/envs.py --device cpu --nworld 1 2 --steps 5 --out /tmp/envs.json

An env step is one control period (the task's decimation of MuJoCo steps) of every world, action
to observation; env steps/s counts world-steps (nworld x steps / s). "graph" off runs the same
launches eagerly. Randomisation is "init" (drawn at the first reset: autoresets keep the graph).
"""

import argparse
import json
import time

import numpy as np
import robot
import warp as wp

from mjsponge.envs.vector import SpongeVectorEnv


def bench(task, nworld, steps, device, graph, baseline=False, solve="auto"):
  env = SpongeVectorEnv(task, num_envs=nworld, device=device, randomize="init")
  env.use_graph = graph
  name, block, regs = robot.parse_solve(solve)
  sm = env.sim.sponge_model
  sm.fused_solve = {"auto": None, "fused": True, "colors": False}[name]
  sm.fused_block, sm.fused_regs = block, regs
  # the sponge solve as before 2026-12-22: exact math, the contacts searched in every iteration
  env.sim.sponge_model.candidates = not baseline
  env.sim.sponge_model.fast_math = env.sim.sponge_model.fast_math and not baseline
  env.reset(seed=0)
  rng = np.random.default_rng(0)
  acts = rng.uniform(-1, 1, (steps + 2, nworld, env.nact)).astype(np.float32)
  for a in acts[:2]:  # warm-up (and capture)
    env.step(a)
  wp.synchronize_device(env.device)
  t = time.perf_counter()
  for a in acts[2:]:
    env.step(a)
  wp.synchronize_device(env.device)
  dt = time.perf_counter() - t
  return {"task": task, "nworld": nworld, "graph": graph, "steps": steps, "seconds": dt, "env_steps_per_s": nworld * steps / dt,
          "device": str(env.device), "name": wp.get_device(device).name, "particles": 0 if env.sim.water_model is None else env.sim.water_model.n,
          "nodes": env.sim.sponge_model.nnode,
          "baseline": baseline, "solve": solve}


def main():
  p = argparse.ArgumentParser(description=__doc__)
  p.add_argument("--tasks", nargs="+", default=["Lift-v0", "Squeeze-v0"])
  p.add_argument("--nworld", type=int, nargs="+", default=[1, 64, 1024, 4096])
  p.add_argument("--steps", type=int, default=50)
  p.add_argument("--device", default=None)
  p.add_argument("--out", required=True)
  p.add_argument("--graph-only", action="store_true", help="skip the eager runs")
  p.add_argument("--baseline", action="store_true",
                 help="also each case with the sponge solve as before 2026-12-22 (exact math, contacts searched in every iteration: "
                      "`SpongeModel.fast_math` and `candidates` off)")
  p.add_argument("--solve", nargs="+", default=["auto"], metavar="SOLVE",
                 help="the sponge solve, each in turn: auto, fused, fused:BLOCK[:REGS] or colors (benchmarks/robot.py)")
  args = p.parse_args()
  robot.check_solves(p, args.solve)
  device = args.device or ("cuda" if wp.is_cuda_available() else "cpu")
  rows = []
  for task in args.tasks:
    for n in args.nworld:
      graphs = (True,) if args.graph_only else (True, False)
      for graph in (graphs if wp.get_device(device).is_cuda else (False,)):
        for base in ((False, True) if args.baseline else (False,)):
          for solve in args.solve:
            r = bench(task, n, args.steps, device, graph, base, solve)
            print(json.dumps(r), flush=True)
            rows.append(r)
            with open(args.out, "w") as f:  # after every case: a run cut off keeps what it measured
              json.dump(rows, f, indent=1)


if __name__ == "__main__":
  main()
