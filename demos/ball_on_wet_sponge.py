"""A heavy ball falls on a saturated sponge in a tray and presses water out (models/ball_on_wet_sponge.xml).

Usage: python demos/ball_on_wet_sponge.py [--seconds S] [--out FILE] [--width W --height H] [--device D]
"""

import sys

from common import free_camera, run

if __name__ == "__main__":
  sys.exit(run(__doc__, "ball_on_wet_sponge.xml", 1.5, free_camera((0.0, 0.0, 0.05), 0.42, 90.0, -28.0)))
