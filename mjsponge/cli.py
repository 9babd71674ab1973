"""Command line interface: `mjsponge run SCENE`, `mjsponge render SCENE`, `mjsponge view SCENE`, `mjsponge export SCENE`,
`mjsponge keys`
(also `python -m mjsponge`)."""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time
import warnings
from typing import Optional

import mujoco
import numpy as np

from .loading import config
from .simulation import Simulation, SimulationDiverged, load


def step_for(sim: Simulation, seconds: float, progress: bool = True, control=None) -> tuple:
  """Steps `sim` for about `seconds` simulated seconds with a tqdm progress bar.

  control(sim), if given, runs before every step. Returns (MuJoCo steps taken, wall seconds). Ends with `sim.check()`, so a divergence in the
  last steps raises SimulationDiverged here rather than going unnoticed.
  """
  from tqdm import tqdm  # pylint: disable=import-outside-toplevel

  nstep = max(1, round(seconds / sim.timestep))
  chunk = max(1, min(sim.check_every, nstep // 200))
  done = 0
  start = time.perf_counter()
  with tqdm(total=nstep, unit="step", desc="simulating", disable=not progress, dynamic_ncols=True) as bar:
    while done < nstep:
      k = min(chunk, nstep - done)
      if control is None:
        sim.step(k)
      else:
        for _ in range(k):
          control(sim)
          sim.step(1)
      done += k
      bar.update(k)
    sim.check()
  return done, time.perf_counter() - start


def free_bodies(mjm: mujoco.MjModel) -> list:
  """[(body name, qpos address)] of every body with a free joint."""
  out = []
  for j in range(mjm.njnt):
    if mjm.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
      b = int(mjm.jnt_bodyid[j])
      name = mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_BODY, b) or f"body {b}"
      out.append((name, int(mjm.jnt_qposadr[j])))
  return out


def summary(sim: Simulation, scene: str, nstep: int, wall: float, load_wall: Optional[float] = None) -> str:
  """A short text report of a simulation's state after `nstep` steps that took `wall` seconds."""
  sim_time = sim.time
  lines = [
    f"scene:      {scene}",
    f"device:     {sim.device}",
    f"nworld:     {sim.nworld}",
  ]
  if sim.fluids:
    lines.append("particles:  " + ", ".join(f"{name} {view.count}" for name, view in sim.fluids.items()) + " (per world)")
  elif not sim.sponges:
    lines.append("particles:  none (no mjsponge.fluid block)")
  if sim.sponges:
    lines.append("sponges:    " + ", ".join(f"{name} {view.count} nodes" for name, view in sim.sponges.items()))
  lines.append(
    f"substeps:   {sim.nsubstep} per MuJoCo step (substep {sim.substep_dt * 1e3:.4g} ms, step {sim.timestep * 1e3:.4g} ms)"
  )
  if sim.sponge_cycles > 1:
    lines.append(f"solves:     sponges {sim.sponge_cycles} per substep ({sim.sponge_dt * 1e3:.4g} ms each)")
  rate = f", {sim_time / wall:.2g}x real time" if wall > 0 else ""
  load_text = f", load {load_wall:.1f} s" if load_wall is not None else ""
  lines.append(f"wall time:  {wall:.2f} s for {nstep} steps{load_text}{rate}")
  lines.append(f"sim time:   {sim_time:.4f} s")
  over = f" (over {sim.nworld} worlds)" if sim.nworld > 1 else ""
  for name, view in sim.fluids.items():
    x, v, rho = view.positions(), view.velocities(), view.densities()
    speed = np.linalg.norm(v, axis=-1)
    lines.append(
      f"fluid '{name}'{over}: speed mean {speed.mean():.4g} max {speed.max():.4g} m/s, "
      f"density mean {rho.mean():.5g} kg/m^3, z lowest {x[..., 2].min():.4f} highest {x[..., 2].max():.4f} m"
    )
  for name, view in sim.sponges.items():
    x, v = view.positions(), view.velocities()
    speed = np.linalg.norm(v, axis=-1)
    vol = view.volume()
    lines.append(
      f"sponge '{name}'{over}: speed max {speed.max():.4g} m/s, volume {vol.mean() * 1e6:.4g} cm^3 "
      f"(rest {view.block.lattice.tet_volume() * 1e6:.4g}), z lowest {x[..., 2].min():.4f} highest {x[..., 2].max():.4f} m"
    )
    held = view.absorbed_mass()
    per_world = "" if sim.nworld == 1 else " per world: " + ", ".join(f"{m * 1e3:.4g}" for m in held[:8]) + (
      ", ..." if sim.nworld > 8 else "")
    lines.append(f"sponge '{name}': absorbed {held.mean() * 1e3:.4g} g of water{' (mean)' if sim.nworld > 1 else ''}{per_world}")
  bodies = free_bodies(sim.mj_model)
  if bodies:
    qpos = sim.data.qpos.numpy()[0]
    world = " (world 0)" if sim.nworld > 1 else ""
    for name, adr in bodies:
      p = np.where(np.abs(qpos[adr : adr + 3]) < 5e-5, 0.0, qpos[adr : adr + 3])  # no "-0.0000"
      lines.append(f"body '{name}'{world}: final position ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m")
  return "\n".join(lines)


def capacity_warnings(sim: Simulation) -> list:
  """Where MuJoCo Warp ran out of room in the last step (contacts, constraint rows)."""
  out = []
  d = sim.data
  nacon = int(d.nacon.numpy()[0])
  if nacon >= d.naconmax:
    out.append(f"contacts: {nacon} of at most {d.naconmax} (nconmax): contacts were dropped; pass a larger nconmax")
  nefc = d.nefc.numpy()
  if nefc.max() >= d.njmax:
    out.append(f"constraints: {int(nefc.max())} rows of at most {d.njmax} (njmax): constraints were dropped; pass a larger njmax")
  return out


def _warning_lines(caught: list, sim: Simulation) -> list:
  msgs = []
  for w in caught:
    text = f"{w.category.__name__}: {w.message}"
    if text not in msgs:
      msgs.append(text)
  msgs += capacity_warnings(sim)
  return [f"warnings:   {len(msgs) or 'none'}"] + [f"  - {m}" for m in msgs]


def _positive_float(text: str) -> float:
  try:
    v = float(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
  if not v > 0 or v == float("inf"):
    raise argparse.ArgumentTypeError(f"must be a positive number, got '{text}'")
  return v


def _positive_int(text: str) -> int:
  try:
    v = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
  if v < 1:
    raise argparse.ArgumentTypeError(f"must be >= 1, got '{text}'")
  return v


def _error(msg) -> int:
  text = str(msg)
  if text.startswith("mjsponge: "):
    text = text[len("mjsponge: ") :]
  print(f"mjsponge: error: {text}", file=sys.stderr)
  return 2


def _device_error(device: Optional[str]) -> Optional[str]:
  """Quiets Warp's per-module load lines (they would bury the output); says what is wrong with
  the requested device, if anything."""
  import warp as wp  # pylint: disable=import-outside-toplevel

  wp.config.log_level = wp.LOG_WARNING
  if device is not None:
    try:
      wp.get_device(device)
    except (ValueError, RuntimeError) as e:
      return f"device '{device}': {e}"
  return None


def _cmd_run(args) -> int:
  bad = _device_error(args.device)
  if bad:
    return _error(bad)
  print(f"loading {args.scene} (the first load compiles kernels; they are cached afterwards)", file=sys.stderr)
  with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    start = time.perf_counter()
    try:
      sim = load(args.scene, nworld=args.nworld, device=args.device)
    except (ValueError, FileNotFoundError) as e:  # ConfigError is a ValueError
      return _error(e)
    load_wall = time.perf_counter() - start
    try:
      nstep, wall = step_for(sim, args.seconds, progress=not args.no_progress)
    except SimulationDiverged as e:
      return _error(e)
    except KeyboardInterrupt:
      print("mjsponge: interrupted", file=sys.stderr)
      return 130
  print(summary(sim, args.scene, nstep, wall, load_wall))
  print("\n".join(_warning_lines(caught, sim)))
  return 0


def _set_ctrl(sim: Simulation, ctrl: Optional[list]):
  """Holds every world's actuator inputs at `ctrl` (one value per actuator)."""
  if ctrl is None:
    return
  nu = sim.mj_model.nu
  if len(ctrl) != nu:
    names = [mujoco.mj_id2name(sim.mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"#{i}" for i in range(nu)]
    raise ValueError(f"--ctrl: {sim.source} has {nu} actuators ({', '.join(names) or 'none'}), got {len(ctrl)} values")
  sim.data.ctrl.assign(np.tile(np.asarray(ctrl, dtype=np.float32), (sim.nworld, 1)))


def load_control(path: str):
  """The `control(sim) -> ctrl` of a Python file (called before every MuJoCo step; ctrl of shape
  (nworld, nu), or None to leave `sim.data` as the function set it)."""
  import runpy  # pylint: disable=import-outside-toplevel

  if not os.path.isfile(path):
    raise FileNotFoundError(f"--control: no such file: {path}")
  fn = runpy.run_path(path).get("control")
  if not callable(fn):
    raise ValueError(f"--control: {path} defines no function control(sim)")

  def control(sim):
    ctrl = fn(sim)
    if ctrl is not None:
      ctrl = np.broadcast_to(np.asarray(ctrl, dtype=np.float32), (sim.nworld, sim.mj_model.nu))
      sim.data.ctrl.assign(np.ascontiguousarray(ctrl))

  return control


def _cmd_render(args) -> int:
  from .render import video  # pylint: disable=import-outside-toplevel

  bad = _device_error(args.device)
  if bad:
    return _error(bad)
  out = pathlib.Path(args.output or pathlib.Path(args.scene).with_suffix(".mp4").name)
  print(f"loading {args.scene} (the first load compiles kernels; they are cached afterwards)", file=sys.stderr)
  try:
    sim = load(args.scene, nworld=args.nworld, device=args.device)
    _set_ctrl(sim, args.ctrl)
    control = load_control(args.control) if args.control else None
    camera = args.camera
    if camera is not None and camera.isdigit():
      camera = int(camera)
    from .render import Renderer  # pylint: disable=import-outside-toplevel

    renderer = Renderer(sim, camera, args.width, args.height, water=not args.no_water)
  except (ValueError, FileNotFoundError, TypeError) as e:
    return _error(e)
  start = time.perf_counter()
  try:
    if out.suffix.lower() in (".png", ".jpg", ".jpeg"):
      import mediapy  # pylint: disable=import-outside-toplevel

      step_for(sim, args.seconds, progress=not args.no_progress, control=control)
      images = renderer.render()
      paths = [out] if not args.separate else video.world_paths(out, sim.nworld)
      if args.separate:
        for p, img in zip(paths, images):
          mediapy.write_image(p, img)
      else:
        mediapy.write_image(out, video.tile(images) if sim.nworld > 1 else images[0])
      paths = [str(p) for p in paths]
    else:
      paths = video.write_video(
        sim, out, seconds=args.seconds, fps=args.fps, separate=args.separate, progress=not args.no_progress,
        renderer=renderer, control=control,
      )
  except (SimulationDiverged, ValueError, RuntimeError) as e:
    return _error(e)
  except KeyboardInterrupt:
    print("mjsponge: interrupted", file=sys.stderr)
    return 130
  wall = time.perf_counter() - start
  for p in paths:
    print(p)
  print(f"sim time {sim.time:.4f} s, {wall:.1f} s wall ({args.width}x{args.height}, {sim.nworld} world(s))", file=sys.stderr)
  return 0


def _cmd_view(args) -> int:
  """`mjsponge view SCENE`: MuJoCo's viewer on one world, simulated live (mjsponge.viewer)."""
  if args.world >= args.nworld:
    return _error(f"--world {args.world}: there are {args.nworld} worlds (0 to {args.nworld - 1}); raise --nworld")
  bad = _device_error(args.device)
  if bad:
    return _error(bad)
  print(f"loading {args.scene} (the first load compiles kernels; they are cached afterwards)", file=sys.stderr)
  try:
    sim = load(args.scene, nworld=args.nworld, device=args.device)
  except (ValueError, FileNotFoundError) as e:
    return _error(e)
  try:
    from . import viewer  # pylint: disable=import-outside-toplevel

    viewer.view(sim, world=args.world, water=args.water, all_worlds=args.ctrl_all, speed=args.speed)
  except KeyboardInterrupt:
    return 130
  except (ImportError, RuntimeError, mujoco.FatalError) as e:
    return _error(f"could not open MuJoCo's viewer (it needs a display): {e}")
  return 0


def _cmd_export(args) -> int:
  """`mjsponge export SCENE --out clip.usda`: one world as a USD animation (mjsponge.render.usd)."""
  nworld = args.nworld if args.nworld is not None else args.world + 1
  if args.world >= nworld:
    return _error(f"--world {args.world}: there are {nworld} worlds (0 to {nworld - 1}); raise --nworld")
  try:
    from .render import usd  # pylint: disable=import-outside-toplevel

    usd.require_pxr()  # before the load: a missing pxr (or pysplashsurf) is told at once
    if args.water != "points":
      from .render import surface  # pylint: disable=import-outside-toplevel

      surface.require_splashsurf()
  except ImportError as e:
    return _error(e)
  bad = _device_error(args.device)
  if bad:
    return _error(bad)
  print(f"loading {args.scene} (the first load compiles kernels; they are cached afterwards)", file=sys.stderr)
  try:
    sim = load(args.scene, nworld=nworld, device=args.device)
    _set_ctrl(sim, args.ctrl)
    control = load_control(args.control) if args.control else None
  except (ValueError, FileNotFoundError, TypeError) as e:
    return _error(e)
  start = time.perf_counter()
  try:
    path = usd.export_usd(sim, args.out, args.seconds, args.fps, control, world=args.world, progress=not args.no_progress,
                          water=args.water)
  except (SimulationDiverged, ValueError, RuntimeError) as e:
    return _error(e)
  except KeyboardInterrupt:
    print("mjsponge: interrupted", file=sys.stderr)
    return 130
  print(path)
  print(f"sim time {sim.time:.4f} s, {time.perf_counter() - start:.1f} s wall (world {args.world} of {nworld})", file=sys.stderr)
  return 0


def _nonnegative_int(text: str) -> int:
  try:
    v = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
  if v < 0:
    raise argparse.ArgumentTypeError(f"must be >= 0, got '{text}'")
  return v


def _cmd_keys(args) -> int:
  del args
  for i, plugin in enumerate(config.PLUGIN_SPECS):
    if i:
      print()
    print(f"### `{plugin}`\n")
    print(config.key_table(plugin))
  return 0


def _parser() -> argparse.ArgumentParser:
  p = argparse.ArgumentParser(prog="mjsponge", description="Sponges and SPH water in MuJoCo Warp scenes.")
  sub = p.add_subparsers(dest="command", metavar="COMMAND")
  run = sub.add_parser("run", help="simulate an MJCF scene and print a summary")
  run.add_argument("scene", metavar="SCENE", help="MJCF file")
  run.add_argument("--seconds", type=_positive_float, default=1.0, help="simulated seconds (default 1.0)")
  run.add_argument("--nworld", type=_positive_int, default=1, help="worlds simulated in parallel (default 1)")
  run.add_argument("--device", default=None, help="Warp device: cpu, cuda, cuda:1 (default: CUDA if present)")
  run.add_argument("--no-progress", action="store_true", help="no progress bar")
  run.set_defaults(func=_cmd_run)
  ren = sub.add_parser("render", help="simulate an MJCF scene and write a video (or, for .png, the last frame)")
  ren.add_argument("scene", metavar="SCENE", help="MJCF file")
  ren.add_argument("-o", "--output", metavar="OUT", help="video file, .mp4 or .gif, or a .png image (default: SCENE name .mp4)")
  ren.add_argument("--seconds", type=_positive_float, default=3.0, help="simulated seconds (default 3.0)")
  ren.add_argument("--fps", type=_positive_float, default=30.0, help="frames per simulated second (default 30)")
  ren.add_argument("--width", type=_positive_int, default=640, help="pixels (default 640)")
  ren.add_argument("--height", type=_positive_int, default=480, help="pixels (default 480)")
  ren.add_argument("--camera", default=None, help="MJCF camera name or index (default: the first, else a framing of the scene)")
  ren.add_argument("--nworld", type=_positive_int, default=1, help="worlds simulated in parallel, tiled in one video (default 1)")
  ren.add_argument("--separate", action="store_true", help="one file per world (OUT_world0.mp4, ...) instead of tiles")
  ren.add_argument("--device", default=None, help="Warp device: cpu, cuda, cuda:1 (default: CUDA if present)")
  ren.add_argument("--ctrl", type=float, nargs="+", metavar="V", help="hold the actuator inputs at these values")
  ren.add_argument("--control", metavar="FILE.py", help="a Python file defining control(sim) -> ctrl (nworld, nu), called every step")
  ren.add_argument("--no-water", action="store_true", help="leave the water out (quick previews of the rest)")
  ren.add_argument("--no-progress", action="store_true", help="no progress bar")
  ren.set_defaults(func=_cmd_render)
  vw = sub.add_parser("view", help="open MuJoCo's viewer on an MJCF scene and simulate it live")
  vw.add_argument("scene", metavar="SCENE", help="MJCF file")
  vw.add_argument("--nworld", type=_positive_int, default=1, help="worlds simulated in parallel (default 1)")
  vw.add_argument("--world", type=_nonnegative_int, default=0, help="the world shown (default 0)")
  vw.add_argument("--water", choices=("particles", "none"), default="particles",
                  help="how the water is drawn (default particles; F8 switches)")
  vw.add_argument("--ctrl-all", action="store_true", help="the control panel drives every world, not just the one shown")
  vw.add_argument("--speed", type=_positive_float, default=1.0, help="at most this times real time (default 1)")
  vw.add_argument("--device", default=None, help="Warp device: cpu, cuda, cuda:1 (default: CUDA if present)")
  vw.set_defaults(func=_cmd_view)
  ex = sub.add_parser("export", help="simulate an MJCF scene and write one world as a USD animation (needs mjsponge[usd])")
  ex.add_argument("scene", metavar="SCENE", help="MJCF file")
  ex.add_argument("-o", "--out", required=True, metavar="OUT", help="USD file: .usda (text), .usdc or .usd")
  ex.add_argument("--seconds", type=_positive_float, default=3.0, help="simulated seconds (default 3.0)")
  ex.add_argument("--fps", type=_positive_float, default=30.0, help="frames per simulated second (default 30)")
  ex.add_argument("--world", type=_nonnegative_int, default=0, help="the world written (default 0)")
  ex.add_argument("--nworld", type=_positive_int, default=None, help="worlds simulated in parallel (default: --world + 1)")
  ex.add_argument("--device", default=None, help="Warp device: cpu, cuda, cuda:1 (default: CUDA if present)")
  ex.add_argument("--ctrl", type=float, nargs="+", metavar="V", help="hold the actuator inputs at these values")
  ex.add_argument("--control", metavar="FILE.py", help="a Python file defining control(sim) -> ctrl (nworld, nu), called every step")
  ex.add_argument("--water", choices=("points", "surface", "both"), default="points",
                  help="the water as particles (default), as its reconstructed surface mesh (needs mjsponge[hq]), or both")
  ex.add_argument("--no-progress", action="store_true", help="no progress bar")
  ex.set_defaults(func=_cmd_export)
  keys = sub.add_parser("keys", help="print the config keys of mjsponge.fluid and mjsponge.sponge")
  keys.set_defaults(func=_cmd_keys)
  return p


def main(argv: Optional[list] = None) -> int:
  parser = _parser()
  args = parser.parse_args(argv)
  if args.command is None:
    parser.print_help(sys.stderr)
    return 2
  return args.func(args)
