"""Rendering cost: ms per frame, simulation plus rendering at 60 Hz, batched RL images, CPU frames.

  python benchmarks/render.py --out results.json              # GPU: every case below
  python benchmarks/render.py --cases cpu                     # the CPU case alone
  python benchmarks/render.py --scene models/sponge_in_water.xml --cases render sim_render

Cases (all on the paper's scene unless --scene is given: about 8,000 water particles in a glass
tank and a sponge of about 1,000 nodes floating on it, default camera framing):
  render      ms per 640x480 frame, render only (the state does not change between frames);
  sim_render  ms per displayed frame at 60 Hz: the MuJoCo steps of 1/60 s plus one 640x480 frame
              (the paper reports 30 ms for this on a GTX 1080 Ti); the simulation alone is reported too;
  batch       images per second for nworld = 256 at 128x128, render only and with one step per image;
  cpu         seconds per 160x120 frame on the CPU (Warp's CPU kernels run on one thread).
On CUDA the simulation step and the frame are each replayed as CUDA graphs.
"""

import argparse
import math
import time

import warp as wp

import results_file

ALL_CASES = ["render", "sim_render", "batch", "cpu"]


def paper_scene(particles: int = 8000, sponge_nodes: int = 1000, sponge_spacing: float | None = None) -> str:
  """A glass tank with a water block of about `particles` at 5 mm, a 10 x 7 x 4 cm sponge on the
  water with about `sponge_nodes` nodes (or the lattice spacing `sponge_spacing`, in m)."""
  import numpy as np

  from mjsponge.sponge import lattice, shapes

  dx = 0.005
  half = np.array([0.05, 0.035, 0.02])
  nz = 10
  nx = max(int(round(math.sqrt(particles / nz / 0.5))), 2)
  ny = max(int(round(0.5 * nx)), 2)
  # the tank at least as wide as the sponge with 5 mm to spare; fewer layers of water then
  nx = max(nx, int(math.ceil(2 * (half[0] + 0.005) / dx)))
  ny = max(ny, int(math.ceil(2 * (half[1] + 0.005) / dx)))
  nz = max(int(round(particles / (nx * ny))), 2) if nx * ny * nz > 1.2 * particles else nz
  hx, hy, hz = 0.5 * nx * dx, 0.5 * ny * dx, 0.5 * nz * dx
  spacing = sponge_spacing or min((0.004 + 0.0005 * k for k in range(40)), key=lambda l: abs(lattice.build(shapes.box(half), l).nnode - sponge_nodes))
  wall = 'rgba="0.75 0.85 1 0.25"'
  return f"""
<mujoco model="sponge_in_water_bench">
  <extension><plugin plugin="mjsponge.fluid"/><plugin plugin="mjsponge.sponge"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <light pos="0 -0.5 0.8" dir="0 0.5 -1"/>
    <geom name="floor" type="plane" size="0.5 0.5 0.01" rgba="0.8 0.8 0.8 1"/>
    <geom type="box" pos="-{hx + 0.005} 0 {hz * 2}" size="0.005 {hy + 0.01} {hz * 2}" {wall}/>
    <geom type="box" pos="{hx + 0.005} 0 {hz * 2}" size="0.005 {hy + 0.01} {hz * 2}" {wall}/>
    <geom type="box" pos="0 -{hy + 0.005} {hz * 2}" size="{hx + 0.01} 0.005 {hz * 2}" {wall}/>
    <geom type="box" pos="0 {hy + 0.005} {hz * 2}" size="{hx + 0.01} 0.005 {hz * 2}" {wall}/>
    <body name="water" pos="0 0 {hz}">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="{hx} {hy} {hz}"/><config key="spacing" value="{dx}"/>
        <config key="domain" value="{-hx - 0.1} {-hy - 0.1} -0.02 {hx + 0.1} {hy + 0.1} {4 * hz + 0.2}"/>
      </plugin>
    </body>
    <body name="sponge" pos="0 0 {2 * hz + half[2] + 0.005}">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="{half[0]} {half[1]} {half[2]}"/><config key="spacing" value="{spacing:.4f}"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>"""


def _sync(device):
  wp.synchronize_device(device)


def seconds_per_call(fn, device, n):
  """Mean wall time of n calls of fn, the device synchronised before and after, s."""
  _sync(device)
  t = time.perf_counter()
  for _ in range(n):
    fn()
  _sync(device)
  return (time.perf_counter() - t) / n


def describe(sim):
  return {
    "particles": sum(v.count for v in sim.fluids.values()),
    "sponge_nodes": sum(v.count for v in sim.sponges.values()),
    "nworld": sim.nworld,
    "timestep_ms": sim.timestep * 1e3,
    "substeps": sim.nsubstep,
  }


def case_render(scene, device, frames, width=640, height=480):
  import mjsponge
  from mjsponge.render import Renderer

  sim = mjsponge.load(scene, device=device)
  sim.check_every = 10**9
  sim.step(10)  # some motion, and the step compiled and captured
  r = Renderer(sim, None, width, height)
  for _ in range(3):  # compile, capture, one replay
    r.render_device()
  ms = seconds_per_call(r.render_device, device, frames) * 1e3
  return {**describe(sim), "width": width, "height": height, "ms_per_frame": ms, "graph": bool(r._graph)}


def case_sim_render(scene, device, frames, width=640, height=480, hz=60.0):
  import mjsponge
  from mjsponge.render import Renderer

  sim = mjsponge.load(scene, device=device)
  sim.check_every = 10**9
  steps = max(1, round(1.0 / (hz * sim.timestep)))
  r = Renderer(sim, None, width, height)
  sim.step(steps)
  for _ in range(3):
    r.render_device()
  sim_ms = seconds_per_call(lambda: sim.step(steps), device, frames) * 1e3

  def frame():
    sim.step(steps)
    r.render_device()

  total_ms = seconds_per_call(frame, device, frames) * 1e3
  sim.check()
  return {
    **describe(sim), "width": width, "height": height, "display_hz": hz, "steps_per_frame": steps,
    "simulated_ms_per_frame": steps * sim.timestep * 1e3, "sim_ms_per_frame": sim_ms,
    "sim_plus_render_ms_per_frame": total_ms, "paper_gtx1080ti_ms": 30.0,
  }


def case_batch(scene, device, frames, nworld=256, size=128):
  import mjsponge
  from mjsponge.render import Renderer

  sim = mjsponge.load(scene, nworld=nworld, device=device)
  sim.check_every = 10**9
  sim.step(2)
  r = Renderer(sim, None, size, size)
  for _ in range(3):
    r.render_device()
  s = seconds_per_call(r.render_device, device, frames)

  def step_and_render():
    sim.step(1)
    r.render_device()

  s2 = seconds_per_call(step_and_render, device, frames)
  sim.check()
  return {
    **describe(sim), "width": size, "height": size, "ms_per_batch": s * 1e3, "images_per_s": nworld / s,
    "ms_per_batch_with_one_step": s2 * 1e3, "images_per_s_with_one_step": nworld / s2,
  }


def case_cpu(scene, frames, width=160, height=120):
  import mjsponge
  from mjsponge.render import Renderer

  sim = mjsponge.load(scene, device="cpu")
  sim.step(2)
  r = Renderer(sim, None, width, height)
  r.render_device()  # compile
  s = seconds_per_call(r.render_device, "cpu", frames)
  return {**describe(sim), "width": width, "height": height, "s_per_frame": s}


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--device", default=None, help="default: CUDA if present, else CPU (then only the cpu case runs)")
  ap.add_argument("--scene", default=None, help="an MJCF file instead of the built-in paper scene")
  ap.add_argument("--cases", nargs="*", default=None, choices=ALL_CASES)
  ap.add_argument("--frames", type=int, default=30, help="frames timed per GPU case (default 30)")
  ap.add_argument("--cpu-frames", type=int, default=3)
  ap.add_argument("--out", default=None, help="write the results as JSON here")
  args = ap.parse_args()
  wp.config.log_level = wp.LOG_WARNING
  wp.init()
  device = wp.get_device(args.device or ("cuda" if wp.is_cuda_available() else "cpu"))
  cases = args.cases or (ALL_CASES if device.is_cuda else ["cpu"])
  scene = args.scene or paper_scene()
  results = {"device": str(device), "device_name": device.name, "scene": args.scene or "paper_scene()",
             "warp": wp.__version__}
  for case in cases:
    if case == "cpu":
      r = case_cpu(scene, args.cpu_frames)
      print(f"cpu         {r['width']}x{r['height']}: {r['s_per_frame']:.3f} s per frame "
            f"({r['particles']} particles, {r['sponge_nodes']} sponge nodes)", flush=True)
    elif not device.is_cuda:
      print(f"{case}: skipped (needs CUDA; device is {device})")
      continue
    elif case == "render":
      r = case_render(scene, device, args.frames)
      print(f"render      640x480: {r['ms_per_frame']:.2f} ms per frame ({r['particles']} particles, "
            f"{r['sponge_nodes']} sponge nodes, graph={r['graph']})", flush=True)
    elif case == "sim_render":
      r = case_sim_render(scene, device, args.frames)
      print(f"sim_render  60 Hz, {r['steps_per_frame']} steps + 640x480: {r['sim_plus_render_ms_per_frame']:.2f} ms per "
            f"frame (simulation alone {r['sim_ms_per_frame']:.2f} ms; paper: 30 ms on a GTX 1080 Ti)", flush=True)
    else:
      r = case_batch(scene, device, max(3, args.frames // 3))
      print(f"batch       {r['nworld']} worlds at {r['width']}x{r['height']}: {r['images_per_s']:.0f} images/s render only, "
            f"{r['images_per_s_with_one_step']:.0f} images/s with a step each", flush=True)
    results[case] = r
    results_file.save(args.out, results)


if __name__ == "__main__":
  main()
