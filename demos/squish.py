"""A saturated sponge squeezed between two plates, as in the paper (models/squish_planes_wet.xml).

The top plate (a mocap body) comes down at 4 cm/s to 40% of the sponge's thickness, then holds.
Usage: python demos/squish.py [--seconds S] [--out FILE] [--width W --height H] [--device D]
"""

import sys

from common import free_camera, run

SPEED, TRAVEL = 0.04, 0.024  # m/s, m
_start = {}


def control(sim):
  if "mocap" not in _start:
    _start["mocap"] = sim.data.mocap_pos.numpy().copy()
  mp = _start["mocap"].copy()
  mp[..., 2] -= min(SPEED * sim.time, TRAVEL)
  sim.data.mocap_pos.assign(mp)


if __name__ == "__main__":
  sys.exit(run(__doc__, "squish_planes_wet.xml", 1.2, free_camera((0.0, 0.0, 0.025), 0.3, 90.0, -22.0), control=control))
