"""Two grips twist a saturated sponge by 180 degrees and wring water out of it (models/wring.xml).

The grips turn over 0.7 s (after 0.2 s to settle), then hold.
Usage: python demos/wring.py [--seconds S] [--out FILE] [--width W --height H] [--device D]
"""

import math
import sys

import numpy as np

from common import free_camera, run

SETTLE, TURN = 0.2, 0.7  # s


def control(sim):
  a = 0.5 * math.pi * min(max(sim.time - SETTLE, 0.0) / TURN, 1.0)
  sim.data.ctrl.assign(np.tile(np.array([a, -a], dtype=np.float32), (sim.nworld, 1)))


if __name__ == "__main__":
  sys.exit(run(__doc__, "wring.xml", 1.5, free_camera((0.0, 0.0, 0.13), 0.4, 70.0, -20.0), control=control))
