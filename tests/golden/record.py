"""Records the golden states the refactor is checked against: each shipped scene, 50 MuJoCo
steps on the CPU. Run from the repository root: `python tests/golden/record.py [out_dir]`.

The states in tests/data/golden were first recorded on 2026-12-15, before the Model/State split,
and again on 2026-12-17 after changes meant to move them: bodies that move within the step,
drops that stick to walls, the fluid grid that fits its box; and on 2026-12-18 when the sponge
solve began to move displacements with the float32 remainder carried; sponge_in_water alone again
later that day, when the sponges in wet scenes began to solve several times per water substep,
and again when the implicit drag began to be exchanged solve by solve (the only scene with
several solves); on 2026-12-18 (sixth session) for every sponge scene when the volume term became
ln J (stiffer far from rest) and a sponge's pore water began to be counted from porosity x
saturation x volume (it had been 1 / porosity of that in the wet scenes); wring alone on
2026-12-21, when that volume began to leave out what solid geoms take of the sponge (its grips);
the four wet scenes with a sponge (sponge_in_water, ball_on_wet_sponge, squish_planes_wet, wring)
on 2026-12-22 (third session), when a node's saturation began to be read over the share of its
kernel inside the sponge and over-full pores began to push water out.
`tests/test_golden.py` compares the current code
with them. Record again (and say why in the commit) when a change of the physics is meant to
move them.
"""

import os
import sys

import numpy as np

import mjsponge

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES = [
  "sponge_in_water", "ball_on_wet_sponge", "squish_planes_wet", "dam_break_sponge", "wring",
  "tank", "sponge_hang", "squish_planes", "sponge_drop",
]
NSTEP = 50


def state(sim) -> dict:
  out = {
    "qpos": sim.data.qpos.numpy(), "qvel": sim.data.qvel.numpy(), "wrench": sim.body_wrench(),
  }
  for name, f in sim.fluids.items():
    out[f"fluid/{name}/x"] = f.positions()
    out[f"fluid/{name}/v"] = f.velocities()
  for name, s in sim.sponges.items():
    out[f"sponge/{name}/x"] = s.positions()
    out[f"sponge/{name}/v"] = s.velocities()
    out[f"sponge/{name}/saturation"] = s.saturation()
  return out


def drive(sim, name, k, mocap0):
  """Open-loop control like the demos', so that moving bodies are part of the record."""
  if name == "wring":
    a = 0.5 * np.pi * min(1.0, (k + 1) / 40)
    sim.data.ctrl.assign(np.array([[a, -a]], dtype=np.float32))
  elif name == "squish_planes_wet":
    mp = mocap0.copy()
    mp[..., 2] -= 0.04 * sim.time
    sim.data.mocap_pos.assign(mp)


def run(name):
  sim = mjsponge.load(os.path.join(ROOT, "models", name + ".xml"), device="cpu")
  mocap0 = sim.data.mocap_pos.numpy().copy()
  for k in range(NSTEP):
    drive(sim, name, k, mocap0)
    sim.step(1)
  return state(sim)


if __name__ == "__main__":
  out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "tests", "data", "golden")
  os.makedirs(out, exist_ok=True)
  for name in sys.argv[2:] or SCENES:
    np.savez_compressed(os.path.join(out, name + ".npz"), **run(name))
    print(name, flush=True)
