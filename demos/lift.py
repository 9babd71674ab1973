"""The gantry picks up the dry sponge by friction and lifts it 10 cm (models/robots/gantry_gripper.xml).

Scripted with mjsponge.robots.scripts.grasp_and_lift: open the pads to 6.8 cm and descend 8 cm to
the sponge's mid-height; close until the pads squeeze with 2 N; lift 10 cm; hold. The sponge is
not pinned: only the pads' friction carries it. Prints the lift and the slip at the end.
Usage: python demos/lift.py [--seconds S] [--out FILE] [--width W --height H] [--nworld N] [--device D]
"""

import sys

import numpy as np

from common import run
from mjsponge.robots.scripts import grasp_and_lift

_task = {}


def setup(sim):
  _task["t"] = grasp_and_lift(sim, verbose=True)


def control(sim):
  task = _task["t"]
  was = task.finished
  task(sim)
  if task.finished and not was:
    tcp0, c0 = task.marks["lifted_from"]
    rise = task.arm.site_pos().numpy()[:, 2] - tcp0
    srise = sim.sponges["sponge"].positions()[:, :, 2].mean(1) - c0
    force = -sim.data.actuator_force.numpy()[:, task.arm.gripper.model.actuator]
    print(f"lift {np.round(rise * 1e3, 1)} mm, sponge {np.round(srise * 1e3, 1)} mm, "
          f"slip {np.round((rise - srise) * 1e3, 2)} mm, grip force {np.round(force, 2)} N", file=sys.stderr)


if __name__ == "__main__":
  sys.exit(run(__doc__, "robots/gantry_gripper.xml", 0.8, "task", control=control, setup=setup))
