"""The shipped scenes against states recorded before the Model/State split (50 steps, CPU).

`tests/golden/record.py` recorded them. Scenes without both water and a sponge must match bit
for bit. Where water meets a sponge, the pore coupling now computes each water-node pair's force
once and adds it to the node with an atomic sum (it was gathered per node before): the node
forces agree to 1.6e-7 of their summed terms, a rounding difference that the stiff sponge
dynamics amplify, so positions are held to 10 um, a thousandth of the scenes' 1 cm spacing
(measured: 6.6 um at most, in sponge_in_water.xml's water).

Scenes without a sponge match bit for bit. The dry sponge scenes matched bit for bit on the
machine that recorded them, but not on another (an AMD EPYC with numpy 2.4.6, 2026-12-21):
there they differ by float32 rounding, positions by 5e-8 m, node velocities by 2.4e-5 m/s (a
position's last bit over a substep), body wrenches by 1e-6 N, while water-only tank.xml stays
bit-identical; the difference most likely enters with the lattice, which numpy builds on the
host. So dry sponge scenes are held to DRY_TOLERANCE: 20 times the positions' difference (a
ten-thousandth of the 1 cm spacing), 40 times the velocities' (a thousandth of a 1 m/s fall) and
100 times the wrenches' (an eight-hundredth of the 0.08 N that sponge_hang's holder carries).
"""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "golden"))
import record  # noqa: E402  pylint: disable=wrong-import-position

DATA = os.path.join(os.path.dirname(__file__), "data", "golden")
WET_TOLERANCE = 1e-5  # m
DRY_TOLERANCE = {"x": 1e-6, "qpos": 1e-6, "v": 1e-3, "qvel": 1e-3, "wrench": 1e-4}  # m, rad, m/s, N


@pytest.mark.slow
@pytest.mark.parametrize("name", record.SCENES)
def test_scene_matches_its_recorded_state(name):
  old = np.load(os.path.join(DATA, name + ".npz"))
  new = record.run(name)
  assert set(old.files) == set(new)
  wet = any(k.startswith("fluid/") for k in new) and any(k.startswith("sponge/") for k in new)
  sponge = any(k.startswith("sponge/") for k in new)
  for key in old.files:
    if not sponge:
      np.testing.assert_array_equal(new[key], old[key], err_msg=key)
    elif not wet:
      tol = DRY_TOLERANCE.get(key.split("/")[-1], 0.0)
      np.testing.assert_allclose(new[key], old[key], rtol=0, atol=tol, err_msg=key)
    elif key.endswith("/x"):
      np.testing.assert_allclose(new[key], old[key], rtol=0, atol=WET_TOLERANCE, err_msg=key)
