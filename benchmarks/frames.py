"""Still frames of the paper's five scenes and two robot scenes, 640x480, from their named cameras.

  python benchmarks/frames.py                       # simulate, render, write PNGs
  python benchmarks/frames.py --suffix _before      # the same frames under another name
  python benchmarks/frames.py --scenes wring ball_on_wet_sponge --reuse

Each scene is stepped on the CPU for a fraction of a second with its own drive (a falling ball, a
plate coming down, grips turning), far enough for the action to show, then rendered from the
camera named below. The simulated state (bodies, sponge nodes and saturation, water particles) is
kept in --state-dir, so `--reuse` renders the same instant again after a change to the renderer
without simulating it again. PNGs go to benchmarks/results/frames/<scene><suffix>.png.
"""

import argparse
import math
import os
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUT = os.path.join(HERE, "results", "frames")


def _squeeze(speed: float, travel: float):
  """Mocap plate down at `speed` (m/s) for `travel` (m), written every step (a mocap body that
  jumps between steps strikes the sponge instead of pressing it)."""
  start = {}

  def control(sim):
    if "mocap" not in start:
      start["mocap"] = sim.data.mocap_pos.numpy().copy()
    mp = start["mocap"].copy()
    mp[..., 2] -= min(speed * sim.time, travel)
    sim.data.mocap_pos.assign(mp)

  return control


def _ctrl(values):
  """A constant control, (nu,)."""

  def control(sim):
    c = np.tile(np.asarray(values, dtype=np.float32), (sim.nworld, 1))
    sim.data.ctrl.assign(c)

  return control


def _wring(rate: float, limit: float):
  """Grips turning in opposite senses at `rate` rad/s up to `limit` rad: ctrl = [a, -a]."""

  def control(sim):
    a = min(rate * sim.time, limit)
    sim.data.ctrl.assign(np.tile(np.array([a, -a], dtype=np.float32), (sim.nworld, 1)))

  return control


def _wring_rig(rate: float, limit: float):
  """wring_rig.xml from its grasped "home" key: twist west = a, east = -a, a slight pull."""

  def control(sim):
    a = min(rate * sim.time, limit)
    c = np.array([-0.01, a, 0.01, -a, -0.05, 0.022, 0.022], dtype=np.float32)
    sim.data.ctrl.assign(np.tile(c, (sim.nworld, 1)))

  return control


def _gantry(sim):
  """gantry_gripper.xml: the open gripper comes down onto the sponge and closes on it."""
  t = sim.time
  z = -0.08 * min(t / 0.12, 1.0)  # the TCP at the sponge's mid-height
  width = 0.08 if t < 0.13 else 0.02
  c = np.array([0.0, 0.0, z, 0.0, width], dtype=np.float32)
  sim.data.ctrl.assign(np.tile(c, (sim.nworld, 1)))


# wring_rig starts from qpos0, not its grasped "home" key: with the water the model now holds,
# reset(keyframe="home") reported particles leaving the domain at step 0 (2026-12-18)
# scene: (model file, camera, simulated seconds, control(sim) called every step or None, keyframe)
SCENES = {
  "sponge_in_water": ("models/sponge_in_water.xml", "front", 0.3, None, None),
  "ball_on_wet_sponge": ("models/ball_on_wet_sponge.xml", "front", 0.22, None, None),
  "dam_break_sponge": ("models/dam_break_sponge.xml", "front", 0.25, None, None),
  "squish_planes_wet": ("models/squish_planes_wet.xml", "front", 0.2, _squeeze(0.12, 0.024), None),
  "wring": ("models/wring.xml", "front", 0.25, _wring(6.0, 1.2), None),
  "gantry_gripper": ("models/robots/gantry_gripper.xml", "task", 0.25, _gantry, "home"),
  "wring_rig": ("models/robots/wring_rig.xml", "task", 0.25, _wring_rig(6.0, 1.2), None),
}


def _state_arrays(sim):
  """The arrays a frame is drawn from, by name."""
  d = sim.data
  out = {"qpos": d.qpos, "qvel": d.qvel, "ctrl": d.ctrl, "mocap_pos": d.mocap_pos, "mocap_quat": d.mocap_quat}
  if sim.sponge_model is not None:
    out["sponge_x"] = sim.sponge_state.x
    out["sponge_saturation"] = sim.sponge_state.saturation
  if sim.water_model is not None:
    out["water_x"] = sim.water_state.x_ordered
  return out


def save_state(sim, path):
  np.savez(path, time=sim.time, **{k: a.numpy() for k, a in _state_arrays(sim).items()})


def load_state(sim, path):
  saved = np.load(path)
  for k, a in _state_arrays(sim).items():
    if a.size == 0:
      continue
    if k not in saved or saved[k].shape != a.numpy().shape:
      raise ValueError(f"{path}: '{k}' missing or of another shape; simulate again without --reuse")
    a.assign(saved[k])
  return float(saved["time"])


def simulate(name, sim, seconds, control, keyframe):
  if keyframe is not None:
    sim.reset(keyframe=keyframe)
  nstep = int(math.ceil(seconds / sim.timestep))
  t0 = time.perf_counter()
  for _ in range(nstep):
    if control is not None:
      control(sim)
    sim.step()
  print(f"{name}: {nstep} steps ({sim.time:.3f} s simulated) in {time.perf_counter() - t0:.1f} s", flush=True)
  return sim.time


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--scenes", nargs="*", default=list(SCENES), choices=list(SCENES))
  ap.add_argument("--suffix", default="", help="appended to each PNG's name (e.g. _before)")
  ap.add_argument("--out", default=OUT)
  ap.add_argument("--state-dir", default=os.path.join(tempfile.gettempdir(), "mjsponge_frames"))
  ap.add_argument("--reuse", action="store_true", help="render the saved state instead of simulating")
  ap.add_argument("--width", type=int, default=640)
  ap.add_argument("--height", type=int, default=480)
  ap.add_argument("--device", default="cpu")
  args = ap.parse_args()

  import mediapy

  import mjsponge
  from mjsponge import render

  os.makedirs(args.out, exist_ok=True)
  os.makedirs(args.state_dir, exist_ok=True)
  for name in args.scenes:
    path, camera, seconds, control, keyframe = SCENES[name]
    sim = mjsponge.load(os.path.join(ROOT, path), device=args.device)
    state = os.path.join(args.state_dir, f"{name}.npz")
    if args.reuse and os.path.exists(state):
      t = load_state(sim, state)
    else:
      t = simulate(name, sim, seconds, control, keyframe)
      save_state(sim, state)
    r = render.Renderer(sim, camera, args.width, args.height)
    r.render()  # the first frame compiles
    t0 = time.perf_counter()
    img = r.render()[0]
    dt = time.perf_counter() - t0
    png = os.path.join(args.out, f"{name}{args.suffix}.png")
    mediapy.write_image(png, img)
    print(f"{name}: t = {t:.3f} s, camera '{camera}', frame {dt:.2f} s -> {png}", flush=True)


if __name__ == "__main__":
  main()
