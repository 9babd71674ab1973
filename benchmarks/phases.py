"""Where the fused sponge solve's time goes: its colour passes, its contact pass, its pushes.

  python benchmarks/phases.py --out phases.json            # CUDA (one block per world)
  python benchmarks/phases.py --device cpu --reps 2        # a check that it runs

One MuJoCo step of each scene runs as usual, and the last sponge solve's inputs are kept. That
solve is then launched again and again from a CUDA graph, each time from the same displacements, with parts of it left out: the rigid contacts (no colliders), the surfaces'
pushes (no surface nodes), both, and all of it (no iterations: the launch and its copies). The
differences give each phase's cost per iteration; "with_gathers" adds what runs before the launch
(the BVH's refit, the candidates' gathers); the colours alone divided by 24 passes and the
iterations give one colour pass, a block barrier included. "fast_math" is the solve compiled with
CUDA's approximate division and square root (`SpongeModel.fast_math`). "every_query" is the whole solve the
way it ran before the candidates were gathered once per solve: each surface node asks the BVH in
every iteration and each node tests every geom (the same results, `tests/test_selfcontact.py`,
`tests/test_sponge.py`).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import warp as wp

import render
import results_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = {
  "paper": None,  # render.paper_scene()
  "panda_dry_sponge": os.path.join(ROOT, "models", "robots", "panda_gripper.xml"),
}


def _last_solve(sim):
  """Steps twice (on CUDA: the step's capture and a replay) and returns the arguments of the
  step's last sponge solve; the arrays are the ones the graph reads."""
  from mjsponge.sponge import solver  # pylint: disable=import-outside-toplevel

  seen = {}
  orig = solver.solve

  def keep(*args):
    seen["args"] = args
    return orig(*args)

  solver.solve = keep
  try:
    sim.step(2)
  finally:
    solver.solve = orig
  wp.synchronize_device(sim.device)
  return seen["args"]


def _timed(device, reps, rounds, body):
  """ms per call of body(), from a graph of `reps` calls replayed `rounds` times."""
  if not device.is_cuda:
    t = time.perf_counter()
    for _ in range(reps):
      body()
    return (time.perf_counter() - t) / reps * 1e3
  with wp.ScopedCapture(device=device) as cap:
    for _ in range(reps):
      body()
  wp.capture_launch(cap.graph)
  wp.synchronize_device(device)
  t = time.perf_counter()
  for _ in range(rounds):
    wp.capture_launch(cap.graph)
  wp.synchronize_device(device)
  return (time.perf_counter() - t) / (rounds * reps) * 1e3


def profile(name, device, reps, rounds):
  import mjsponge
  from mjsponge.sponge import lattice, selfcontact, solver  # pylint: disable=import-outside-toplevel
  from mjsponge.sponge.model import NearGeoms  # pylint: disable=import-outside-toplevel

  sim = mjsponge.load(SCENES[name] or render.paper_scene(), device=device)
  sm = sim.sponge_model
  sm.fused_solve = True
  sm.fast_math = False  # the variants below exact; "fast_math" with it
  sim.check_every = 10**9
  model, state, cs, poses, dt, imp = _last_solve(sim)
  dx0 = wp.clone(state.dx)  # the multipliers need no reset: the first sweep starts them at zero
  empty = selfcontact.SurfaceNodes()
  empty.node = wp.zeros(0, dtype=int, device=device)
  empty.radius = wp.zeros(0, dtype=float, device=device)
  empty.reach = wp.zeros(0, dtype=float, device=device)
  empty.apart = wp.zeros(0, dtype=float, device=device)

  # the pushes' and contacts' candidates all marked "too many": the per-iteration searches
  every_pairs = selfcontact.Pairs()
  every_pairs.bvh = state.surfaces.pairs.bvh
  every_pairs.root = state.surfaces.pairs.root
  every_pairs.item = state.surfaces.pairs.item
  every_pairs.count = wp.full(state.surfaces.pairs.count.shape, -1, dtype=int, device=device)
  every_near = NearGeoms()
  every_near.geom = state.near.geom
  every_near.count = wp.full(state.near.count.shape, -1, dtype=int, device=device)

  def copies():
    wp.copy(state.dx, dx0)

  def variant(**kw):
    def body():
      copies()
      solver.launch_fused(model, state, cs, poses, dt, imp, **kw)

    return _timed(device, reps, rounds, body)

  base = _timed(device, reps, rounds, copies)
  ms = {
    "full": variant(),
    "no_contacts": variant(ncollider=0),
    "no_pushes": variant(surf=empty),
    "colours": variant(ncollider=0, surf=empty),
    "no_iterations": variant(iterations=0),
    "every_query": variant(pairs=every_pairs, near=every_near),
  }

  def whole():  # the refit and the gathers before the launch, as a step runs them
    copies()
    solver.solve(model, state, cs, poses, dt, imp)

  ms["with_gathers"] = _timed(device, reps, rounds, whole)
  model.fast_math = True  # approximate division and square root (CUDA only)
  ms["fast_math"] = variant()
  ms["fast_math_colours"] = variant(ncollider=0, surf=empty)
  model.fast_math = False
  ms = {k: v - base for k, v in ms.items()}
  it = model.iterations
  us_iter = lambda a, b: (ms[a] - ms[b]) / it * 1e3
  sizes = np.diff(model.color_start)
  row = {
    "scene": name, "nnode": model.nnode, "ntet": int(model.color_start[-1]), "nsurf": state.surfaces.nsurf,
    "ncollider": cs.ncollider, "iterations": it, "largest_colour": int(sizes.max()),
    "ms_per_solve": ms,
    "us_per_colour_pass": (ms["colours"] - ms["no_iterations"]) / (it * lattice.NCOLOR) * 1e3,
    "us_per_colour_pass_fast_math": (ms["fast_math_colours"] - ms["no_iterations"]) / (it * lattice.NCOLOR) * 1e3,
    "us_contacts_per_iteration": us_iter("no_pushes", "colours"),
    "us_pushes_per_iteration": us_iter("no_contacts", "colours"),
    "us_both_per_iteration": us_iter("full", "colours"),
    "us_both_per_iteration_every_query": us_iter("every_query", "colours"),
    "pairs_per_surface_node": float(np.mean(np.maximum(state.surfaces.pairs.count.numpy(), 0))),
    "geoms_per_node": float(np.mean(np.maximum(state.near.count.numpy(), 0))),
  }
  print(f"{name}: {model.nnode} nodes, {row['ntet']} tets (largest colour {row['largest_colour']}), {row['nsurf']} surface nodes, "
        f"{cs.ncollider} colliders, {it} iterations; ms per solve " + ", ".join(f"{k} {v:.4f}" for k, v in ms.items()))
  print(f"  colour pass {row['us_per_colour_pass']:.2f} us ({row['us_per_colour_pass_fast_math']:.2f} with fast math); per iteration: contacts {row['us_contacts_per_iteration']:.2f} us, "
        f"pushes {row['us_pushes_per_iteration']:.2f} us, both {row['us_both_per_iteration']:.2f} us "
        f"({row['us_both_per_iteration_every_query']:.2f} us searching every iteration); {row['pairs_per_surface_node']:.2f} candidate "
        f"pairs per surface node, {row['geoms_per_node']:.2f} geoms per node")
  return row


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--device", default=None)
  ap.add_argument("--scenes", nargs="*", default=list(SCENES), choices=list(SCENES))
  ap.add_argument("--reps", type=int, default=20, help="solves per graph")
  ap.add_argument("--rounds", type=int, default=20, help="graph replays")
  ap.add_argument("--out", default=None)
  args = ap.parse_args()
  wp.init()
  device = wp.get_device(args.device)
  results = {"device": device.name, "rows": []}
  for name in args.scenes:
    results["rows"].append(profile(name, device, args.reps, args.rounds))
    results_file.save(args.out, results)


if __name__ == "__main__":
  main()
