"""Builds Warp's kernel cache for a CUDA card on a machine without one, to carry to the card.

  WARP_CACHE_PATH=/tmp/gpucache python benchmarks/aot_cache.py --arch 90

Every scene of the GPU measurements (`benchmarks/gpu.sh`: tests/test_gpu.py, the sponge, robot,
environment, render and fluid benchmarks) is loaded and stepped on the CPU, which creates all the kernels they use (MuJoCo
Warp builds some per model) and leaves their CPU objects in the cache (test_gpu.py's CPU reference
needs them); each module is then compiled to a CUBIN for `--arch` with NVRTC. On the card, Warp
finds a module under the same content hash and loads it instead of compiling, provided it chose
CUBIN output (`warp.config.cuda_output = "cubin"`; gpu.sh sets it). A stale or foreign entry is
never misused: a changed kernel has another hash and is compiled there as usual.
"""

import argparse
import os
import sys
import time
import warnings

import warp as wp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))


def build_kernels(fused_shapes=()):
  """Loads and steps every scene the GPU run uses, on the CPU, rendering where the run renders."""
  import fluid
  import render
  import robot
  import sponge

  import mjsponge
  from mjsponge.render import Renderer

  models = os.path.join(ROOT, "models")
  for name in ("tank.xml", "sponge_hang.xml", "ball_on_wet_sponge.xml"):  # tests/test_gpu.py
    mjsponge.load(os.path.join(models, name), nworld=2, device="cpu").step(2)
  mjsponge.load(sponge.sponge_xml(1000, 2), nworld=2, device="cpu").step(2)
  robot.time_sponge(2, wp.get_device("cpu"), 1)
  robot.time_rigid(2, wp.get_device("cpu"), 1)
  mjsponge.load(fluid.tank_xml(1000), nworld=2, device="cpu").step(2)
  import envs  # benchmarks/envs.py: the environments' own kernels and scenes

  for task in ("Lift-v0", "Squeeze-v0"):
    envs.bench(task, 2, 1, "cpu", False)
  sim = mjsponge.load(render.paper_scene(), nworld=2, device="cpu")
  sim.step(2)
  Renderer(sim, None, 16, 12).render_device()
  from mjsponge.sponge import solver

  for shape in fused_shapes:  # the fused solve's other blocks and register caps (benchmarks/robot.py --solve fused:B:R)
    block, *regs = (int(v) for v in shape.split(":"))
    solver.fused_variant(True, block, regs[0] if regs else None)


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--arch", type=int, nargs="+", default=[90], help="SM architectures (90: H100 and H200)")
  ap.add_argument("--modules", nargs="*", default=None, metavar="PREFIX",
                  help="compile only the modules whose names start so (after changing one kernel file; the cache keeps the rest)")
  ap.add_argument("--fused-shapes", nargs="*", default=["96:168", "192:168"], metavar="BLOCK[:REGS]",
                  help="fast-math fused solves for these threads per world and register caps (the defaults: what "
                       "`solver.fused_shape` picks beyond one world per SM for the Panda's and the environments' sponge, "
                       "and for the paper scene's and squeeze.xml's)")
  args = ap.parse_args()
  wp.init()
  t0 = time.perf_counter()
  build_kernels(args.fused_shapes)
  from warp._src.context import user_modules  # every module that holds kernels, by name

  mods = [m for m in list(user_modules.values()) if m.kernels]
  if args.modules:
    mods = [m for m in mods if any(m.name.startswith(p) for p in args.modules)]
  print(f"scenes stepped in {time.perf_counter() - t0:.0f} s; compiling {len(mods)} modules for sm_{args.arch}")
  t0 = time.perf_counter()
  with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # generic kernels without overloads are skipped, and say so
    for m in mods:
      wp.compile_aot_module(m, arch=args.arch, use_ptx=False)
  print(f"compiled in {time.perf_counter() - t0:.0f} s into {wp.config.kernel_cache_dir}")


if __name__ == "__main__":
  main()
