"""Two grippers grasp the ends of a saturated sponge and wring it, each turning by 126 degrees
(models/robots/wring_rig.xml; mjsponge.robots.scripts.WringScript).

Prints the sponge's own twist (rigid fits of its two ends) and the water it holds. The twist
peaks at about 200 degrees as the turn ends (0.95 s); held longer, the twisted wet sponge slips
in the pads, unwinds and flings drops out of the rig.
Usage: python demos/wring_grippers.py [--seconds S] [--out FILE] [--width W --height H] [--nworld N] [--device D]
"""

import sys

import numpy as np

from common import run
from mjsponge.robots.scripts import WringScript

_task = {}


def setup(sim):
  _task["t"] = WringScript(sim)
  _task["n"] = 0


def control(sim):
  task = _task["t"]
  task(sim)
  _task["n"] += 1
  if _task["n"] % 10 == 0:
    twist = task.measure()
    if _task["n"] % 100 == 0:
      print(f"t = {sim.time:.2f} s: twist {np.degrees(twist.mean()):.0f} deg, "
            f"sponge holds {sim.sponges['sponge'].absorbed_mass().mean() * 1e3:.0f} g", file=sys.stderr)


if __name__ == "__main__":
  sys.exit(run(__doc__, "robots/wring_rig.xml", 1.0, "task", control=control, setup=setup))
