"""What the demo scripts share: their command line, a free camera, and writing the video."""

import argparse
import pathlib
import sys
import time

import mujoco
import warp as wp

import mjsponge
from mjsponge.render import video

ROOT = pathlib.Path(__file__).resolve().parents[1]


def free_camera(lookat, distance, azimuth=90.0, elevation=-25.0) -> mujoco.MjvCamera:
  cam = mujoco.MjvCamera()
  cam.type = mujoco.mjtCamera.mjCAMERA_FREE
  cam.lookat[:] = lookat
  cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
  return cam


def run(doc: str, scene: str, seconds: float, camera, control=None, setup=None) -> int:
  """Parses the demo's arguments, simulates `scene` (models/...) and writes its video.

  control(sim) runs before every MuJoCo step; setup(sim) once after loading.
  """
  p = argparse.ArgumentParser(description=doc.splitlines()[0])
  p.add_argument("--seconds", type=float, default=seconds, help=f"simulated seconds (default {seconds})")
  p.add_argument("--out", default=None, help="video file (default: the scene's name .mp4 in the current folder)")
  p.add_argument("--width", type=int, default=640)
  p.add_argument("--height", type=int, default=480)
  p.add_argument("--fps", type=float, default=30.0)
  p.add_argument("--nworld", type=int, default=1, help="worlds, tiled in the video")
  p.add_argument("--device", default=None, help="Warp device (default: CUDA if present, else CPU)")
  args = p.parse_args()
  wp.config.log_level = wp.LOG_WARNING
  path = ROOT / "models" / scene
  out = args.out or f"{path.stem}.mp4"
  print(f"loading {path.name} (the first run compiles kernels, a few minutes on CPU)", file=sys.stderr)
  sim = mjsponge.load(path, nworld=args.nworld, device=args.device)
  if setup is not None:
    setup(sim)
  start = time.perf_counter()
  paths = video.write_video(sim, out, seconds=args.seconds, fps=args.fps, width=args.width, height=args.height,
                            camera=camera, control=control)
  wall = time.perf_counter() - start
  absorbed = ", ".join(f"'{n}' {v.absorbed_mass().mean() * 1e3:.1f} g" for n, v in sim.sponges.items())
  print(f"wrote {', '.join(paths)}: {sim.time:.2f} s simulated in {wall:.0f} s; water held: {absorbed or 'none'}")
  return 0


def scripted(make_task, report):
  """setup(sim) and control(sim) for `run` that drive the ScriptedTask `make_task(sim)` and call
  `report(sim)` (a line to print) whenever a phase ends."""
  state = {}

  def setup(sim):
    state["task"] = make_task(sim)

  def control(sim):
    task = state["task"]
    phase = task.phase
    task(sim)
    if task.phase != phase:
      print(f"  {report(sim)}", file=sys.stderr)

  return setup, control

