"""The gantry grasps a saturated sponge, carries it over a bowl and squeezes the water out
(models/robots/squeeze.xml; mjsponge.robots.scripts.squeeze_over_bowl).

Prints the water held by the sponge and the water in the bowl as the phases go by.
Usage: python demos/squeeze.py [--seconds S] [--out FILE] [--width W --height H] [--nworld N] [--device D]
"""

import sys

from common import run, scripted
from mjsponge.robots.scripts import squeeze_over_bowl

setup, control = scripted(
  lambda sim: squeeze_over_bowl(sim, verbose=True),
  lambda sim: f"sponge holds {sim.sponges['sponge'].absorbed_mass().mean() * 1e3:.0f} g, "
              f"bowl {sim.water_in_site('bowl').mean() * 1e3:.0f} g",
)

if __name__ == "__main__":
  sys.exit(run(__doc__, "robots/squeeze.xml", 1.6, "task", control=control, setup=setup))
