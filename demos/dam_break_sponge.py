"""A water column breaks along a channel and carries a sponge downstream (models/dam_break_sponge.xml).

Usage: python demos/dam_break_sponge.py [--seconds S] [--out FILE] [--width W --height H] [--device D]
"""

import sys

from common import free_camera, run

if __name__ == "__main__":
  sys.exit(run(__doc__, "dam_break_sponge.xml", 1.5, free_camera((0.3, 0.0, 0.12), 0.95, 90.0, -25.0)))
