"""One MuJoCo step of a scene, launched kernel by kernel inside a CUDA profiler range, for Nsight
Compute (the hardware counters of the kernels that carry the step: stall reasons, occupancy,
registers, the instructions where warps wait).

  ncu --profile-from-start off --clock-control none --set full -k regex:solve_fused -c 1 \
      -o paper python benchmarks/ncu_step.py --scene paper

The step runs eagerly (a graph's kernels are not profiled one by one) with the solve the captured
step would take, after three steps that load the modules and settle the scene.
"""

from __future__ import annotations

import argparse
import ctypes
import os

import warp as wp

import render

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = {
  "paper": None,  # render.paper_scene()
  "panda_dry_sponge": os.path.join(ROOT, "models", "robots", "panda_gripper.xml"),
  "squeeze": os.path.join(ROOT, "models", "robots", "squeeze.xml"),
}


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--scene", default="paper", choices=list(SCENES))
  ap.add_argument("--warm", type=int, default=3, help="eager steps before the profiled one")
  ap.add_argument("--nworld", type=int, default=1, help="worlds batched (4096: the colour launches of a batched solve)")
  ap.add_argument("--device", default="cuda:0", help="cpu: a check that it runs (no profiler range)")
  ap.add_argument("--fused-block", type=int, default=None, help="the fused solve's threads per world (SpongeModel.fused_block; default: the rule's)")
  ap.add_argument("--fused-regs", type=int, default=None, help="its register cap (SpongeModel.fused_regs)")
  args = ap.parse_args()
  wp.config.cuda_output = "cubin"  # the kernel cache of benchmarks/aot_cache.py holds CUBINs
  import mjsponge  # pylint: disable=import-outside-toplevel
  from mjsponge import stepper  # pylint: disable=import-outside-toplevel
  from mjsponge.sponge.solver import fused_shape, use_fused  # pylint: disable=import-outside-toplevel

  device = wp.get_device(args.device)
  sim = mjsponge.load(SCENES[args.scene] or render.paper_scene(), nworld=args.nworld, device=device)
  sim.sponge_model.fused_solve = use_fused(sim.sponge_model, device, sim.nworld, captured=True)
  sim.sponge_model.fused_block, sim.sponge_model.fused_regs = args.fused_block, args.fused_regs
  sim.check_every = 10**9
  with wp.ScopedDevice(device):
    for _ in range(args.warm):
      stepper.step(sim)
      sim._count_step()
    wp.synchronize_device(device)
    cuda = ctypes.CDLL("libcuda.so.1") if device.is_cuda else None
    if cuda is not None:
      cuda.cuProfilerStart()
    stepper.step(sim)
    wp.synchronize_device(device)
    if cuda is not None:
      cuda.cuProfilerStop()
  shape = fused_shape(sim.sponge_model, device, sim.nworld) if sim.sponge_model.fused_solve else None
  print(f"{args.scene}: one step profiled ({sim.nworld} worlds, solve {f'fused {shape}' if shape else 'colour launches'})")


if __name__ == "__main__":
  main()
