"""A dry sponge column stands in a pool and draws water up by capillary suction (models/sponge_in_water.xml).

Watch the column darken from the bottom as it wets.
Usage: python demos/sponge_in_water.py [--seconds S] [--out FILE] [--width W --height H] [--device D]
"""

import sys

from common import free_camera, run

if __name__ == "__main__":
  sys.exit(run(__doc__, "sponge_in_water.xml", 3.0, free_camera((0.0, 0.0, 0.07), 0.4, 90.0, -22.0)))
