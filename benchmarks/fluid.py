"""Fluid step throughput: mjsponge tank scenes against Warp's own SPH example.

  python benchmarks/fluid.py --out results.json            # GPU (CUDA graph), default sizes
  python benchmarks/fluid.py --device cpu --cases 8000x1   # a quick CPU run

Each case is PARTICLESxNWORLD. Reported per case: ms per MuJoCo step (all substeps, coupling and
MuJoCo Warp's step1/step2), substeps per step, and particle-substeps per second. Warp's
example_sph (shipped with warp-lang; Mueller kernels, hash grid, no rigid bodies) runs with the
same particle counts in the same process for comparison, timed per substep, as shipped (support
radius equal to the particle spacing: a handful of neighbours) and at mjsponge's support radius
of twice the spacing (about 33 neighbours, like mjsponge's water: the like-for-like figure).
"""

import argparse
import os
import time

import numpy as np
import warp as wp

import results_file

DEFAULT_CASES = ["8000x1", "64000x1", "256000x1", "1000000x1", "4000x64"]


def tank_xml(n: int, dx: float = 0.01) -> str:
  # a water block of about n particles, twice as wide as deep, in a box tank
  nz = max(int(round((n / 4.0) ** (1.0 / 3.0))), 2)
  nx = max(int(round(np.sqrt(n / nz))), 2)
  hx, hz = 0.5 * nx * dx, 0.5 * nz * dx
  return f"""
<mujoco><extension><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <geom type="plane" size="5 5 .1"/>
    <geom type="box" pos="-{hx + 0.05} 0 {hz * 2}" size="0.05 {hx + 0.1} {hz * 2}"/>
    <geom type="box" pos="{hx + 0.05} 0 {hz * 2}" size="0.05 {hx + 0.1} {hz * 2}"/>
    <geom type="box" pos="0 -{hx + 0.05} {hz * 2}" size="{hx + 0.1} 0.05 {hz * 2}"/>
    <geom type="box" pos="0 {hx + 0.05} {hz * 2}" size="{hx + 0.1} 0.05 {hz * 2}"/>
    <body name="floater" pos="0 0 {2 * hz + 0.1}"><freejoint/><geom type="box" size="{hx / 4} {hx / 4} {hz / 4}" density="500"/></body>
    <body name="water" pos="0 0 {hz}">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="{hx} {hx} {hz}"/><config key="spacing" value="{dx}"/>
        <config key="domain" value="{-hx - 0.1} {-hx - 0.1} -0.05 {hx + 0.1} {hx + 0.1} {6 * hz + 0.3}"/>
      </plugin>
    </body>
  </worldbody></mujoco>"""


def time_mjsponge(n, nworld, device, steps):
  import mjsponge

  sim = mjsponge.load(tank_xml(n), nworld=nworld, device=device)
  sim.check_every = 10**9
  npart = sim.fluids["water"].count
  sim.step(2)  # compile and capture the graph
  wp.synchronize_device(device)
  t = time.perf_counter()
  sim.step(steps)
  wp.synchronize_device(device)
  ms = (time.perf_counter() - t) / steps * 1e3
  sim.check()
  return {
    "particles": npart, "nworld": nworld, "substeps": sim.nsubstep, "ms_per_step": ms,
    "particle_substeps_per_s": npart * nworld * sim.nsubstep / (ms * 1e-3),
    "graph": sim._graph is not None,
  }


def time_warp_example(n, device, substeps, support_over_spacing=1):
  """Warp's example_sph sized for about n particles, timed per substep.

  As shipped the example lays particles out at its smoothing length (support radius over spacing
  1: almost no neighbours at rest); with `support_over_spacing` 2, mjsponge's default (the
  `smoothing` key), particles are laid out at half the smoothing length and each weighs an eighth,
  so the mass per volume is the example's own."""
  path = os.path.join(os.path.dirname(wp.__file__), "examples", "core", "example_sph.py")
  r = int(support_over_spacing)
  sl = (32000.0 * r**3 / n) ** (1.0 / 3.0)
  with open(path) as f:
    src = f.read()
  patches = [("self.smoothing_length = 0.8", f"self.smoothing_length = {sl!r}"),
             ('with wp.ScopedTimer("step"):', 'with wp.ScopedTimer("step", active=False):')]
  if r != 1:
    patches += [
      ("self.particle_mass = 0.01 * self.smoothing_length**3", f"self.particle_mass = 0.01 * (self.smoothing_length / {r}) ** 3"),
      ("/ (self.smoothing_length**3)\n", f"/ ((self.smoothing_length / {r}) ** 3)\n"),
      ("inputs=[self.x, self.smoothing_length, self.width", f"inputs=[self.x, self.smoothing_length / {r}, self.width"),
    ]
  for a, b in patches:
    assert src.count(a) == 1, f"warp's example_sph changed ({a!r}): update the benchmark"
    src = src.replace(a, b)
  ns = {"__name__": "warp_example_sph_sized", "__file__": path}
  exec(compile(src, path, "exec"), ns)
  with wp.ScopedDevice(device):
    ex = ns["Example"](stage_path=None)
    ex.sim_step_to_frame_ratio = 1
    ex.step()
    wp.synchronize_device(device)
    ex.sim_step_to_frame_ratio = substeps
    t = time.perf_counter()
    ex.step()
    wp.synchronize_device(device)
    ms = (time.perf_counter() - t) / substeps * 1e3
  return {"particles": ex.n, "support_over_spacing": r, "ms_per_substep": ms, "particle_substeps_per_s": ex.n / (ms * 1e-3)}


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--device", default=None)
  ap.add_argument("--cases", nargs="*", default=DEFAULT_CASES)
  ap.add_argument("--steps", type=int, default=20)
  ap.add_argument("--no-warp-example", action="store_true")
  ap.add_argument("--example-ratios", type=int, nargs="*", default=[1, 2], metavar="R",
                  help="Warp's example at these support radii over spacing (2: mjsponge's own, the like-for-like figure)")
  ap.add_argument("--out", default=None)
  args = ap.parse_args()
  wp.config.log_level = wp.LOG_WARNING
  wp.init()
  device = wp.get_device(args.device or ("cuda" if wp.is_cuda_available() else "cpu"))
  results = {"device": str(device), "device_name": device.name, "mjsponge": [], "warp_example_sph": []}
  for case in args.cases:
    n, nworld = (int(v) for v in case.split("x"))
    r = time_mjsponge(n, nworld, device, args.steps)
    results["mjsponge"].append(r)
    print(f"mjsponge  {r['particles']:>8d} x {nworld:<3d} {r['ms_per_step']:8.2f} ms/step  {r['substeps']:2d} substeps  "
          f"{r['particle_substeps_per_s'] / 1e6:8.2f} M particle-substeps/s  graph={r['graph']}", flush=True)
    for ratio in ([] if args.no_warp_example or nworld != 1 else args.example_ratios):
      e = time_warp_example(n, device, 10, ratio)
      e["mjsponge_particles"] = r["particles"]
      e["mjsponge_over_example"] = r["particle_substeps_per_s"] / e["particle_substeps_per_s"]
      results["warp_example_sph"].append(e)
      print(f"warp sph  {e['particles']:>8d}  h/dx={ratio} {e['ms_per_substep']:8.3f} ms/substep "
            f"{e['particle_substeps_per_s'] / 1e6:8.2f} M particle-substeps/s (mjsponge {e['mjsponge_over_example']:.2f}x)", flush=True)
    results_file.save(args.out, results)


if __name__ == "__main__":
  main()
