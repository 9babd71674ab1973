"""Capillary rise: the sponge's suction against p_c / (rho g) and Darcy's sharp front, at several
resolutions (docs/physics.md, "Validation"). Apart from tests/test_porous.py so that CI's two
workers (`--dist loadfile`) can share the slowest wet tests.
"""

import os

import numpy as np
import pytest

import mjsponge
from scenes import pool_walls

ROOT = os.path.dirname(os.path.dirname(__file__))
G, RHO, NU = 9.81, 1000.0, 1e-6


def _rise(sim) -> float:
  """Height of the wet zone in the column's core above the pool's surface, m."""
  x = sim.fluids["water"].positions()[0]
  r = np.abs(x[:, :2]).max(1)
  return float(np.percentile(x[r < 0.01, 2], 98) - np.percentile(x[r > 0.03, 2], 95))


def sharp_front_rise(t: float, pc: float, k: float, phi: float) -> float:
  """Darcy's sharp front with gravity (Lucas-Washburn): the height z(t) that solves
  t = (nu phi / (K g)) (-z - z_eq ln(1 - z / z_eq)), z_eq = p_c / (rho g)."""
  ze, u = pc / (RHO * G), k * G / (NU * phi)
  lo, hi = 0.0, ze * (1.0 - 1e-12)
  for _ in range(200):
    z = 0.5 * (lo + hi)
    lo, hi = (z, hi) if (-z - ze * np.log(1.0 - z / ze)) / u < t else (lo, z)
  return lo


@pytest.mark.slow
def test_capillary_rise_reaches_pc_over_rho_g():
  sim = mjsponge.load(os.path.join(ROOT, "models", "sponge_in_water.xml"), device="cpu")
  cfg = sim.sponges["sponge"].block.config
  pc = cfg["suction"]
  rises = {}
  for t in (0.6, 1.0, 1.5):
    sim.step(int(round(t / sim.timestep)) - int(round(sim.time / sim.timestep)))
    rises[t] = _rise(sim)
  rise = rises[1.5]
  print(f"capillary rise {rise:.4f} m, p_c/(rho g) = {pc / (RHO * G):.4f} m")
  assert abs(rise - pc / (RHO * G)) < 0.25 * pc / (RHO * G), f"rise {rise:.4f} m, expected {pc / (RHO * G):.4f}"
  # and on the way, against the sharp-front solution (the model's front is diffuse: it runs 34% slow
  # after 0.1 s, while the submerged part fills, and 16% slow at 0.8 s)
  for t, z in rises.items():
    zs = sharp_front_rise(t, pc, cfg["permeability"], cfg["porosity"])
    assert abs(z - zs) < 0.25 * zs, f"at {t} s the wet zone is {z * 100:.2f} cm up, the sharp front {zs * 100:.2f} cm"


RISE_POOL = """
<mujoco model="rise_{name}">
  <extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.5 0.01"/>
    {walls}
    <body name="sponge" pos="0 0 0.0801">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.02 0.02 0.08"/><config key="spacing" value="{lattice}"/>
        <config key="suction" value="785"/><config key="permeability" value="1e-8"/><config key="iterations" value="4"/>
        <config key="solves" value="1"/>
      </plugin>
    </body>
    <body name="water" pos="0 0 0.015">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.06 0.06 0.015"/><config key="spacing" value="{water}"/>
        <config key="domain" value="-0.08 -0.08 -0.01 0.08 0.08 0.2"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>"""


@pytest.mark.slow
@pytest.mark.parametrize("water, lattice", [
  pytest.param(0.01, 0.005, id="water1cm-lattice5mm"),
  pytest.param(0.005, 0.01, id="water5mm-lattice1cm"),
  # 510 s of CI on its own (2026-12-22), which took the suite to 34 minutes: run with --validation
  pytest.param(0.005, 0.005, id="water5mm-lattice5mm", marks=pytest.mark.validation),
])
def test_capillary_rise_does_not_depend_on_resolution(water, lattice):
  # sponge_in_water.xml's column (p_c / (rho g) = 8 cm; 6.9 cm at 1 cm and 1 cm) in a 12 cm pool, at
  # the other resolutions. Water at 5 mm in a 1 cm lattice rose 3.0 cm while the suction kernel
  # was the water's (support = one spacing of the lattice); it is now at least two spacings.
  # The rise does not depend on the column's stiffness: it solves once per substep (`solves`); with
  # the 4-7 solves its stress wave asks for, the 5 mm lattices took 14 and 17 minutes of CI.
  # CPU: about 4, 4 and 8.5 minutes with both cores busy (the last runs with --validation).
  xml = RISE_POOL.format(name=f"{water}_{lattice}", walls=pool_walls(0.0, 0.0, 0.06, 0.04, "w_"), water=water, lattice=lattice)
  sim = mjsponge.load(xml, device="cpu")
  pc = sim.sponges["sponge"].block.config["suction"]
  sim.step(int(round(1.5 / sim.timestep)))
  rise, expect = _rise(sim), pc / (RHO * G)
  assert abs(rise - expect) < 0.25 * expect, f"rise {rise * 100:.2f} cm, p_c / (rho g) = {expect * 100:.2f} cm"
