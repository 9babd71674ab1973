"""The gantry picks up a dry sponge and wipes a puddle off the table with it
(models/robots/wipe.xml; mjsponge.robots.scripts.wipe_puddle).

Prints the water taken up and the water left in the tray as the phases go by.
Usage: python demos/wipe.py [--seconds S] [--out FILE] [--width W --height H] [--nworld N] [--device D]
"""

import sys

from common import run, scripted
from mjsponge.robots.scripts import wipe_puddle

setup, control = scripted(
  lambda sim: wipe_puddle(sim, verbose=True),
  lambda sim: f"sponge holds {sim.sponges['sponge'].absorbed_mass().mean() * 1e3:.1f} g, "
              f"tray {sim.water_in_site('tray').mean() * 1e3:.1f} g",
)

if __name__ == "__main__":
  sys.exit(run(__doc__, "robots/wipe.xml", 2.4, "task", control=control, setup=setup))
