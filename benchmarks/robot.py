"""A robot with a sponge: the Franka-like arm of models/robots/panda_gripper.xml and its dry sponge.

  python benchmarks/robot.py --out results.json                # GPU: nworld 1, 64, 1024, 4096
  python benchmarks/robot.py --device cpu --nworld 1

For each nworld: ms per MuJoCo step and world-steps per second of the scene with its sponge
(mjsponge), and of the same arm with a rigid box of the sponge's size in its place stepped by
MuJoCo Warp alone (the baseline, same run, same card). On CUDA both are replayed as CUDA graphs.
"""

import argparse
import os
import time

import mujoco
import mujoco_warp as mjw
import warp as wp

import results_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, "models", "robots", "panda_gripper.xml")


def rigid_spec(scene: str = SCENE) -> mujoco.MjSpec:
  """The scene's rigid part: every plugin removed (water blocks leave nothing), the body "sponge"
  a free box of its size and density (the sponge's default 30 kg/m^3 unless set)."""
  from mjsponge.loading import mjcf  # pylint: disable=import-outside-toplevel

  mjcf.ensure_plugin_registered()  # so that the file's plugin elements parse
  spec = mujoco.MjSpec.from_file(scene)
  for body in spec.bodies:
    if not body.plugin.active:
      continue
    cfg = dict(body.plugin.config)
    body.plugin.active = False
    if body.name == "sponge":
      body.add_freejoint()
      body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[float(v) for v in cfg["size"].split()],
                    density=float(cfg.get("density", "30")))
  for p in list(spec.plugins):
    spec.delete(p)
  return spec


def _timed(step, device, steps):
  step()  # capture / warm up
  wp.synchronize_device(device)
  t = time.perf_counter()
  for _ in range(steps):
    step()
  wp.synchronize_device(device)
  return (time.perf_counter() - t) / steps * 1e3


def parse_solve(solve: str):
  """"fused:BLOCK[:REGS]" -> ("fused", BLOCK, REGS): the fused solve with BLOCK threads per world
  and at most REGS registers a thread (`SpongeModel.fused_block`, `fused_regs`); other names pass."""
  name, *shape = solve.split(":")
  if name not in ("auto", "search", "fused", "shared", "colors") or len(shape) > 2 or (shape and name != "fused"):
    raise argparse.ArgumentTypeError(f"--solve {solve!r}: auto, search, fused, fused:BLOCK[:REGS], shared or colors")
  block = int(shape[0]) if shape else None
  regs = int(shape[1]) if len(shape) > 1 else None
  return name, block, regs


def scene_with_sponge_contact(contact: str, tmp: str) -> str:
  """The Panda scene's path, or with contact "off" a copy of models/robots in tmp whose sponge
  has `sponge_contact` off (its surface not searched for contacts with itself)."""
  if contact == "on":
    return SCENE
  import shutil

  robots = os.path.join(tmp, "robots")
  if not os.path.isdir(robots):
    shutil.copytree(os.path.dirname(SCENE), robots)
  path = os.path.join(robots, os.path.basename(SCENE))
  with open(SCENE) as f:
    xml = f.read()
  tag = '<plugin plugin="mjsponge.sponge">\n'
  assert xml.count(tag) == 1, "the Panda scene's sponge changed: update the benchmark"
  with open(path, "w") as f:
    f.write(xml.replace(tag, tag + f'        <config key="sponge_contact" value="{contact}"/>\n'))
  return path


def check_solves(parser, solves, allowed=("auto", "fused", "colors")):
  """parser.error for a `--solve` value that is not one of `allowed` (fused:BLOCK[:REGS] counts as
  fused), before anything runs, so that a typo does not cost a run on the card."""
  for solve in solves:
    try:
      ok = parse_solve(solve)[0] in allowed
    except argparse.ArgumentTypeError:
      ok = False
    if not ok:
      parser.error(f"--solve {solve!r}: {', '.join(allowed)} (fused also as fused:BLOCK[:REGS])")


def time_sponge(nworld, device, steps, solve="auto", contact="on"):
  import tempfile

  import mjsponge

  with tempfile.TemporaryDirectory() as tmp:
    sim = mjsponge.load(scene_with_sponge_contact(contact, tmp), nworld=nworld, device=device)
  solve, block, regs = parse_solve(solve)
  sim.sponge_model.fused_block, sim.sponge_model.fused_regs = block, regs
  sim.sponge_model.fused_solve = {"auto": None, "search": None, "fused": True, "shared": True, "colors": False}[solve]
  sim.sponge_model.shared_solve = solve == "shared"
  # "search": the solve as before 2026-12-22's fourth session (exact math, contacts searched in every iteration)
  sim.sponge_model.candidates = solve != "search"
  sim.sponge_model.fast_math = solve != "search"
  sim.check_every = 10**9
  ms = _timed(lambda: sim.step(1), device, steps)
  sim.check()
  return ms, sim


def time_rigid(nworld, device, steps):
  mjm = rigid_spec().compile()
  with wp.ScopedDevice(device):
    m = mjw.put_model(mjm)
    d = mjw.make_data(mjm, nworld=nworld)
    graph = {}

    def step():
      if device.is_cuda:
        if "g" not in graph:
          with wp.ScopedCapture(device=device) as cap:
            mjw.step(m, d)
          graph["g"] = cap.graph
        wp.capture_launch(graph["g"])
      else:
        mjw.step(m, d)

    return _timed(step, device, steps)


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--device", default=None)
  ap.add_argument("--nworld", type=int, nargs="*", default=[1, 64, 1024, 4096])
  ap.add_argument("--steps", type=int, default=20)
  ap.add_argument("--solve", nargs="*", default=["auto"], metavar="SOLVE",
                  help="the sponge solve, each in turn: auto, search, fused (in the rule's shape, `solver.fused_shape`), "
                       "fused:BLOCK[:REGS] (threads per world, register cap; fused:256 for the full block at any world count), "
                       "shared or colors (benchmarks/sponge.py)")
  ap.add_argument("--sponge-contact", nargs="*", default=["on"], choices=["on", "off"],
                  help="the sponge's `sponge_contact` key, each in turn (off: no search for the surface meeting itself)")
  ap.add_argument("--out", default=None)
  args = ap.parse_args()
  for solve in args.solve:
    try:
      parse_solve(solve)
    except argparse.ArgumentTypeError as e:
      ap.error(str(e))
  wp.config.log_level = wp.LOG_WARNING
  wp.init()
  from mjsponge.sponge.solver import fused_shape, use_fused, use_shared  # pylint: disable=import-outside-toplevel

  device = wp.get_device(args.device or ("cuda" if wp.is_cuda_available() else "cpu"))
  results = {"device": str(device), "device_name": device.name, "scene": "models/robots/panda_gripper.xml", "cases": []}
  rigid = {}  # nworld -> MuJoCo Warp's ms per step, measured once per world count
  for nw, solve, contact in ((n, s, c) for n in args.nworld for s in args.solve for c in args.sponge_contact):
    ms, sim = time_sponge(nw, device, args.steps, solve, contact)
    if nw not in rigid:
      rigid[nw] = time_rigid(nw, device, args.steps)
    ms_rigid = rigid[nw]
    r = {
      "nworld": nw, "solve": solve, "sponge_contact": contact, "sponge_nodes": sum(v.count for v in sim.sponges.values()), "substeps": sim.nsubstep,
      "timestep_ms": sim.timestep * 1e3, "ms_per_step": ms, "world_steps_per_s": nw / (ms * 1e-3),
      "rigid_ms_per_step": ms_rigid, "rigid_world_steps_per_s": nw / (ms_rigid * 1e-3), "sponge_over_rigid": ms / ms_rigid,
      "fused_solve": bool(use_fused(sim.sponge_model, device, nw, captured=sim._graph is not None)),
      "shared_solve": bool(use_shared(sim.sponge_model, device)),
      "fused_shape": list(fused_shape(sim.sponge_model, device, nw)) if use_fused(sim.sponge_model, device, nw) else None,
    }
    results["cases"].append(r)
    results_file.save(args.out, results)
    print(f"robot x {nw:<5d} {solve:<10s} contact {contact:<3s} {ms:8.3f} ms/step ({r['world_steps_per_s']:,.0f} world-steps/s)  rigid {ms_rigid:7.3f} ms "
          f"({r['rigid_world_steps_per_s']:,.0f}/s)  ratio {r['sponge_over_rigid']:.1f}  fused={r['fused_solve']}", flush=True)
    del sim


if __name__ == "__main__":
  main()
