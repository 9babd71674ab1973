"""The paper's Figure 3 on this machine: time per displayed 60 Hz frame against scene size.

  python benchmarks/figure3.py --out benchmarks/results/figure3_gpu.json       # GPU, every sweep
  python benchmarks/figure3.py --quick --device cpu --out /tmp/f3.json         # a small CPU run
  python benchmarks/figure3.py --plot benchmarks/results/figure3_gpu.json      # the plot (matplotlib)

A displayed frame is 1/60 s of simulation (the MuJoCo steps it takes) plus one 640x480 ray-marched
render, as in the paper ("Real-time Sponge and Fluid Simulation", 30 ms per frame for 8192 particles
and 1024 sponge nodes on a GTX 1080 Ti). Sweeps, all on `render.paper_scene` (a tank of water at
5 mm with a 10 x 7 x 4 cm sponge floating on it):
  particles  4k to 1M water particles with about 1k sponge nodes;
  nodes      1k to 100k sponge nodes (finer lattices of the same sponge) with 4k particles;
  worlds     models/robots/squeeze.xml batched over 1 to 4096 worlds (simulation only).
Each case reports the simulation alone and the simulation plus the render, in ms per frame.
References from the same run on the same card: Warp's own SPH example at each particle count, both
as shipped (support radius = particle spacing) and at mjsponge's support radius of twice the
spacing; and MuJoCo Warp stepping the rigid part of the squeeze scene alone (`robot.rigid_spec`:
the plugins removed, the sponge replaced by a box of its size and mass). On CUDA the simulation
and the render are replayed as CUDA graphs. The JSON is written after every case.
"""

from __future__ import annotations

import argparse
import os
import time

import warp as wp

import fluid
import render
import results_file
import robot

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAST_MATH = True  # --exact-math: False
SEARCH_EVERY_ITERATION = False  # --search-every-iteration
SQUEEZE = os.path.join(ROOT, "models", "robots", "squeeze.xml")
PAPER_MS = 30.0  # GTX 1080 Ti, 8192 particles and 1024 nodes, with rendering
REAL_TIME_MS = 1000.0 / 60.0
TARGET_MS = 3.0  # the project's target for the paper's scene: 10x the paper


def sponge_spacing(nodes: int) -> float:
  """The lattice spacing (m) that gives the benchmark sponge about `nodes` nodes (nodes ~ 1/l^3)."""
  import numpy as np

  from mjsponge.sponge import lattice, shapes

  half = np.array([0.05, 0.035, 0.02])
  l = 0.01
  for _ in range(3):
    l *= (lattice.build(shapes.box(half), l).nnode / nodes) ** (1.0 / 3.0)
  return l


def frame_case(particles, nodes, device, frames, width, height, render_too=True):
  """ms per displayed frame of the paper scene at this size: simulation, and simulation + render."""
  import mjsponge
  from mjsponge.render import Renderer

  sim = mjsponge.load(render.paper_scene(particles, sponge_spacing=sponge_spacing(nodes)), device=device)
  sim.sponge_model.fast_math = FAST_MATH
  sim.sponge_model.candidates = not SEARCH_EVERY_ITERATION
  sim.check_every = 10**9
  steps = max(1, round(1.0 / (60.0 * sim.timestep)))
  sim.step(steps)  # compiles and captures
  sim_ms = render.seconds_per_call(lambda: sim.step(steps), device, frames) * 1e3
  out = {
    **render.describe(sim), "steps_per_frame": steps, "simulated_ms_per_frame": steps * sim.timestep * 1e3,
    "sim_ms_per_frame": sim_ms, "width": width, "height": height,
  }
  if render_too:
    r = Renderer(sim, None, width, height)
    for _ in range(2):  # compile, capture
      r.render_device()

    def frame():
      sim.step(steps)
      r.render_device()

    out["sim_render_ms_per_frame"] = render.seconds_per_call(frame, device, frames) * 1e3
    out["render_ms"] = render.seconds_per_call(r.render_device, device, frames) * 1e3
  out["diverged_worlds"] = int(sim.diverged().sum())  # reported, not raised: the other cases still run
  nsub = out["substeps"] * steps
  out["particle_substeps_per_s"] = out["particles"] * nsub / (sim_ms * 1e-3)
  out["node_substeps_per_s"] = out["sponge_nodes"] * nsub / (sim_ms * 1e-3)
  return out


def worlds_case(nworld, device, frames, solve="auto"):
  import mjsponge

  sim = mjsponge.load(SQUEEZE, nworld=nworld, device=device)
  sim.sponge_model.fast_math = FAST_MATH
  sim.sponge_model.candidates = not SEARCH_EVERY_ITERATION
  name, block, regs = robot.parse_solve(solve)  # checked by main (`robot.check_solves`)
  sim.sponge_model.fused_solve = {"auto": None, "fused": True, "colors": False}[name]
  sim.sponge_model.fused_block, sim.sponge_model.fused_regs = block, regs
  sim.check_every = 10**9
  steps = max(1, round(1.0 / (60.0 * sim.timestep)))
  sim.step(steps)
  s = render.seconds_per_call(lambda: sim.step(steps), device, frames)
  diverged = int(sim.diverged().sum())
  from mjsponge.sponge.solver import fused_shape, use_fused

  fused = bool(use_fused(sim.sponge_model, device, nworld))
  return {
    "diverged_worlds": diverged, "solve": solve, "fused_solve": fused,
    "fused_shape": list(fused_shape(sim.sponge_model, device, nworld)) if fused else None,
    **render.describe(sim), "steps_per_frame": steps, "sim_ms_per_frame": s * 1e3,
    "world_steps_per_s": nworld * steps / s, "realtime_factor_per_world": steps * sim.timestep / s,
  }


def rigid_case(nworld, device, frames):
  import mujoco_warp as mjw

  mjm = robot.rigid_spec(SQUEEZE).compile()
  steps = max(1, round(1.0 / (60.0 * mjm.opt.timestep)))
  with wp.ScopedDevice(device):
    m = mjw.put_model(mjm)
    d = mjw.make_data(mjm, nworld=nworld)
    graph = {}

    def run():
      for _ in range(steps):
        mjw.step(m, d)

    def step():
      if device.is_cuda:
        if "g" not in graph:
          with wp.ScopedCapture(device=device) as cap:
            run()
          graph["g"] = cap.graph
        wp.capture_launch(graph["g"])
      else:
        run()

    step()
    s = render.seconds_per_call(step, device, frames)
  return {"nworld": nworld, "steps_per_frame": steps, "ms_per_frame": s * 1e3, "world_steps_per_s": nworld * steps / s}


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--device", default=None, help="default: CUDA if present, else CPU")
  ap.add_argument("--sweeps", nargs="*", default=["particles", "nodes", "worlds"], choices=["particles", "nodes", "worlds", "combined"])
  ap.add_argument("--particles", type=int, nargs="*", default=[4000, 8000, 16000, 64000, 256000, 1000000])
  ap.add_argument("--nodes", type=int, nargs="*", default=[1000, 4000, 10000, 30000, 100000])
  ap.add_argument("--nworld", type=int, nargs="*", default=[1, 64, 1024, 4096])
  ap.add_argument("--combined", nargs="*", default=["1000000x100000"], metavar="PxN",
                  help="the 'combined' sweep: P particles with an N-node sponge in one scene (the 100-substeps/s target)")
  ap.add_argument("--solve", nargs="*", default=["auto"], metavar="SOLVE",
                  help="the worlds sweep's sponge solve, each in turn: auto, fused, fused:BLOCK[:REGS] or colors (as robot.py)")
  ap.add_argument("--frames", type=int, default=5, help="displayed frames timed per case")
  ap.add_argument("--size", type=int, nargs=2, default=[640, 480], metavar=("W", "H"))
  ap.add_argument("--quick", action="store_true", help="tiny sizes, for a check on the CPU")
  ap.add_argument("--no-reference", action="store_true", help="skip Warp's SPH example and MuJoCo Warp alone")
  ap.add_argument("--exact-math", action="store_true", help="the paper scene's sponge solve without fast math (`SpongeModel.fast_math`)")
  ap.add_argument("--search-every-iteration", action="store_true",
                  help="the sponge's contacts searched in every iteration, as before the candidates were gathered per solve "
                       "(`SpongeModel.candidates`: the same results, the old cost)")
  ap.add_argument("--out", default=None)
  ap.add_argument("--plot", default=None, metavar="JSON", help="plot a results file (PNG beside it) and exit")
  args = ap.parse_args()
  global FAST_MATH, SEARCH_EVERY_ITERATION  # pylint: disable=global-statement
  FAST_MATH, SEARCH_EVERY_ITERATION = not args.exact_math, args.search_every_iteration
  if args.plot:
    print(plot(args.plot))
    return
  robot.check_solves(ap, args.solve)  # the worlds sweep's, before any sweep runs
  if args.quick:
    args.particles, args.nodes, args.nworld, args.frames, args.size = [600], [300], [1, 2], 1, [64, 48]
  wp.config.log_level = wp.LOG_WARNING
  wp.init()
  device = wp.get_device(args.device or ("cuda" if wp.is_cuda_available() else "cpu"))
  w, h = args.size
  res = {"device": str(device), "device_name": device.name, "warp": wp.__version__, "fast_math": FAST_MATH,
         "search_every_iteration": SEARCH_EVERY_ITERATION, "paper_ms": PAPER_MS,
         "real_time_ms": REAL_TIME_MS, "target_ms": TARGET_MS, "particles": [], "nodes": [], "worlds": [],
         "warp_example_sph": [], "rigid": [], "combined": []}
  cases = [("particles", n) for n in args.particles if "particles" in args.sweeps]
  cases += [("nodes", n) for n in args.nodes if "nodes" in args.sweeps]
  cases += [("worlds", (n, solve)) for n in args.nworld for solve in args.solve if "worlds" in args.sweeps]
  cases += [("combined", tuple(int(v) for v in c.split("x"))) for c in args.combined if "combined" in args.sweeps]
  t_start = time.perf_counter()
  for i, (sweep, n) in enumerate(cases):
    tag = f"[{i + 1}/{len(cases)} {time.perf_counter() - t_start:5.0f} s]"
    if sweep == "particles":
      r = frame_case(n, 1000, device, args.frames, w, h)
      res["particles"].append(r)
      print(f"{tag} particles {r['particles']:>8d} nodes {r['sponge_nodes']:>6d}: sim {r['sim_ms_per_frame']:9.2f} ms, "
            f"+render {r['sim_render_ms_per_frame']:9.2f} ms per frame ({r['steps_per_frame']} steps x {r['substeps']} substeps)", flush=True)
      if not args.no_reference:
        for ratio in (1, 2):
          e = fluid.time_warp_example(n, device, 10, ratio)
          e["mjsponge_particles"] = r["particles"]
          e["mjsponge_over_example"] = r["particle_substeps_per_s"] / e["particle_substeps_per_s"]
          res["warp_example_sph"].append(e)
          print(f"{tag}   warp example_sph h/dx={ratio}: {e['particles']} particles, {e['particle_substeps_per_s'] / 1e6:.1f} M "
                f"particle-substeps/s (mjsponge {r['particle_substeps_per_s'] / 1e6:.1f} M, with its sponge)", flush=True)
    elif sweep == "combined":
      r = frame_case(*n, device, args.frames, w, h, render_too=False)
      r["substeps_per_s"] = r["substeps"] * r["steps_per_frame"] / (r["sim_ms_per_frame"] * 1e-3)
      res["combined"].append(r)
      print(f"{tag} combined {r['particles']:>8d} particles, {r['sponge_nodes']:>7d} nodes: sim {r['sim_ms_per_frame']:9.2f} ms per frame, "
            f"{r['substeps_per_s']:.1f} substeps/s", flush=True)
    elif sweep == "nodes":
      r = frame_case(4000, n, device, args.frames, w, h)
      res["nodes"].append(r)
      print(f"{tag} nodes {r['sponge_nodes']:>7d} particles {r['particles']:>6d}: sim {r['sim_ms_per_frame']:9.2f} ms, "
            f"+render {r['sim_render_ms_per_frame']:9.2f} ms per frame ({r['steps_per_frame']} steps x {r['substeps']} substeps)", flush=True)
    else:
      n, solve = n
      r = worlds_case(n, device, args.frames, solve)
      res["worlds"].append(r)
      line = f"{tag} squeeze x {n:<5d} ({solve}): {r['sim_ms_per_frame']:9.2f} ms per frame, {r['world_steps_per_s']:,.0f} world-steps/s"
      if not args.no_reference and solve == args.solve[0]:
        g = rigid_case(n, device, args.frames)
        g["mjsponge_over_rigid"] = r["sim_ms_per_frame"] / g["ms_per_frame"]
        res["rigid"].append(g)
        line += f"; MuJoCo Warp alone {g['ms_per_frame']:.3f} ms ({g['world_steps_per_s']:,.0f}/s), ratio {g['mjsponge_over_rigid']:.1f}"
      print(line, flush=True)
    results_file.save(args.out, res)


def plot(path: str) -> str:
  """Three panels in the paper's style (log-log): frame time against particles, against sponge
  nodes, and world-steps per second against worlds; the paper's 30 ms, real time and the target
  as lines. Returns the PNG's path."""
  import json

  import matplotlib

  matplotlib.use("Agg")
  import matplotlib.pyplot as plt

  with open(path) as f:
    res = json.load(f)
  fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))

  def refs(ax):
    ax.axhline(res["paper_ms"], color="0.4", ls="--", lw=1, label="paper, GTX 1080 Ti (30 ms)")
    ax.axhline(res["real_time_ms"], color="tab:red", ls=":", lw=1, label="real time (16.7 ms)")
    ax.axhline(res["target_ms"], color="tab:green", ls=":", lw=1, label="target (3 ms)")

  for ax, key, xkey, xlabel in ((axes[0], "particles", "particles", "water particles (about 1k sponge nodes)"),
                                (axes[1], "nodes", "sponge_nodes", "sponge nodes (about 4k particles)")):
    rows = res[key]
    if rows:
      xs = [r[xkey] for r in rows]
      ax.loglog(xs, [r["sim_ms_per_frame"] for r in rows], "o-", label="simulation")
      if "sim_render_ms_per_frame" in rows[0]:
        ax.loglog(xs, [r["sim_render_ms_per_frame"] for r in rows], "s-", label="simulation + 640x480 render")
    if key == "particles" and res["warp_example_sph"]:
      for ratio in (1, 2):
        ex = [e for e in res["warp_example_sph"] if e["support_over_spacing"] == ratio]
        # the example's cost for the same particle-substeps per frame as mjsponge's scene
        sub = {r["particles"]: r["substeps"] * r["steps_per_frame"] for r in rows}
        ax.loglog([e["mjsponge_particles"] for e in ex],
                  [e["ms_per_substep"] * sub[e["mjsponge_particles"]] for e in ex], "^:",
                  label=f"Warp example_sph, same substeps, h/dx={ratio} (water only)")
    refs(ax)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("ms per displayed 60 Hz frame")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
  ax = axes[2]
  for solve in dict.fromkeys(r.get("solve", "auto") for r in res["worlds"]):
    rows = [r for r in res["worlds"] if r.get("solve", "auto") == solve]
    label = "squeeze scene (mjsponge)" + ("" if solve == "auto" else f", --solve {solve}")
    ax.loglog([r["nworld"] for r in rows], [r["world_steps_per_s"] for r in rows], "o-", label=label)
  if res["rigid"]:
    ax.loglog([r["nworld"] for r in res["rigid"]], [r["world_steps_per_s"] for r in res["rigid"]], "s:", label="its rigid part, MuJoCo Warp alone")
  ax.set_xlabel("worlds")
  ax.set_ylabel("world-steps per second")
  ax.grid(True, which="both", alpha=0.3)
  ax.legend(fontsize=7)
  fig.suptitle(f"mjsponge, {res['device_name']} ({res['device']})")
  fig.tight_layout()
  png = os.path.splitext(path)[0] + ".png"
  fig.savefig(png, dpi=110)
  return png


if __name__ == "__main__":
  main()
