"""Sponge solver throughput: ms per XPBD iteration (24 colour passes and the contact pass).

  python benchmarks/sponge.py --out results.json          # GPU (CUDA graph), default cases
  python benchmarks/sponge.py --device cpu --cases 1000x1

Each case is NODESxNWORLD. The step is timed at two iteration counts; the difference divided by
the extra iterations and the substeps per step is the cost of one iteration, free of the
per-substep work (prediction, velocities, damping) and of MuJoCo Warp's step.
"""

import argparse
import time

import warp as wp

import results_file

DEFAULT_CASES = ["1000x1", "10000x1", "100000x1", "1000x256"]


def sponge_xml(nodes: int, iterations: int, spacing: float = 0.01) -> str:
  n = max(2, round((nodes / 2.0) ** (1.0 / 3.0)))  # a cube of n cells has about 2 n^3 nodes
  half = 0.5 * n * spacing
  return f"""
<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <geom type="plane" size="5 5 .1"/>
    <body name="sponge" pos="0 0 {half + 0.001}">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="{half} {half} {half}"/><config key="spacing" value="{spacing}"/>
        <config key="iterations" value="{iterations}"/>
      </plugin>
    </body>
  </worldbody></mujoco>"""


def time_step(nodes, nworld, iterations, device, steps, solve="auto"):
  import mjsponge

  sim = mjsponge.load(sponge_xml(nodes, iterations), nworld=nworld, device=device)
  sim.sponge_model.fused_solve = {"auto": None, "fused": True, "shared": True, "colors": False}[solve]
  sim.sponge_model.shared_solve = solve == "shared"
  sim.check_every = 10**9
  sim.step(2)
  wp.synchronize_device(device)
  t = time.perf_counter()
  sim.step(steps)
  wp.synchronize_device(device)
  sim.check()
  return (time.perf_counter() - t) / steps * 1e3, sim


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--device", default=None)
  ap.add_argument("--cases", nargs="*", default=DEFAULT_CASES)
  ap.add_argument("--steps", type=int, default=10)
  ap.add_argument("--out", default=None)
  ap.add_argument("--solve", nargs="*", default=["auto"], choices=["auto", "fused", "shared", "colors"],
                  help="the sponge solve: one launch per substep with the nodes in global (fused) or shared memory (shared, where "
                       "they fit), one per colour (colors), or chosen by size")
  args = ap.parse_args()
  wp.config.log_level = wp.LOG_WARNING
  wp.init()
  from mjsponge.sponge.solver import use_fused, use_shared  # pylint: disable=import-outside-toplevel
  device = wp.get_device(args.device or ("cuda" if wp.is_cuda_available() else "cpu"))
  results = {"device": str(device), "device_name": device.name, "cases": []}
  for case, solve in ((c, s) for c in args.cases for s in args.solve):
    nodes, nworld = (int(v) for v in case.split("x"))
    lo, hi = 2, 10
    t_lo, _ = time_step(nodes, nworld, lo, device, args.steps, solve)
    t_hi, sim = time_step(nodes, nworld, hi, device, args.steps, solve)
    per_iter = (t_hi - t_lo) / ((hi - lo) * sim.nsubstep)
    view = next(iter(sim.sponges.values()))
    r = {
      "nodes": view.count, "tets": int(view.block.lattice.ntet), "nworld": nworld, "substeps": sim.nsubstep,
      "ms_per_step_at_10_iterations": t_hi, "ms_per_iteration": per_iter,
      "tet_solves_per_s": view.block.lattice.ntet * nworld / (per_iter * 1e-3), "graph": sim._graph is not None,
      "solve": solve, "fused": bool(use_fused(sim.sponge_model, device, nworld, captured=sim._graph is not None)),
      "shared": bool(use_shared(sim.sponge_model, device)),
    }
    results["cases"].append(r)
    results_file.save(args.out, results)
    print(f"sponge {r['nodes']:>7d} nodes x {nworld:<4d} {per_iter:8.3f} ms/iteration  {t_hi:8.2f} ms/step (10 it, "
          f"{sim.nsubstep} substeps)  {r['tet_solves_per_s'] / 1e6:8.1f} M tet solves/s  graph={r['graph']} fused={r['fused']} shared={r['shared']}", flush=True)


if __name__ == "__main__":
  main()
