"""SPH water on its own: hydrostatics, the 1952 dam break, walls, batching."""

import os

import mujoco
import numpy as np
import pytest

import mjsponge
from mjsponge import geometry
from mjsponge.loading.blocks import MAX_STRETCH, fluid_lattice

import scenes

HERE = os.path.dirname(__file__)
ROOT = os.path.dirname(HERE)
G = 9.81


def top_surface(z, dx, layers):
  """Free-surface height: median height of the top particle layer plus dx/2 (particles sit at cell
  centres), the top layer being the highest 1/layers of the particles."""
  return float(np.percentile(z, 100.0 * (1.0 - 0.5 / layers))) + 0.5 * dx


@pytest.fixture(scope="module")
def column():
  dx, depth = 0.005, 0.08
  xml = scenes.tank(0.02, 0.02, depth, dx, timestep=0.002,
                    extra='<config key="artificial_viscosity" value="0.1"/><config key="viscosity" value="1e-3"/>')
  sim = mjsponge.load(xml, device="cpu")
  sim.step(500)
  return sim, dx, depth


@pytest.mark.slow
def test_hydrostatic_column(column):
  sim, dx, depth = column
  f = sim.fluids["water"]
  x, p = f.positions()[0], f.pressures()[0]
  speed = np.linalg.norm(f.velocities()[0], axis=1)
  surface = top_surface(x[:, 2], dx, round(depth / dx))
  d = surface - x[:, 2]
  deep = d >= 2 * dx
  slope = np.polyfit(d[deep], p[deep], 1)[0]
  assert slope == pytest.approx(1000 * G, rel=0.05), f"dp/ddepth = {slope:.1f} Pa/m"


@pytest.mark.slow
def test_column_settles(column):
  sim, dx, depth = column
  speed = np.linalg.norm(sim.fluids["water"].velocities()[0], axis=1)
  assert speed.max() < 0.01, f"max speed {speed.max():.4f} m/s after settling"


@pytest.fixture(scope="module")
def dam_break():
  sim = mjsponge.load(os.path.join(ROOT, "models", "dam_break.xml"), device="cpu")
  a = 0.05715
  f = sim.fluids["water"]
  times, fronts = [], []
  while sim.time * np.sqrt(2 * G / a) < 3.4:
    sim.step(2)
    x = f.positions()[0][:, 0]
    times.append(sim.time * np.sqrt(2 * G / a))
    fronts.append(np.percentile(x, 99) / a)  # the front: 99th percentile of x, fixed before running
  return sim, np.array(times), np.array(fronts)


@pytest.mark.slow
def test_dam_break_matches_martin_moyce(dam_break):
  _, T, Z = dam_break
  data = np.loadtxt(os.path.join(HERE, "data", "martin_moyce_1952.csv"), delimiter=",", comments="#", skiprows=4)
  sel = (data[:, 0] >= 1.0) & (data[:, 0] <= 3.0)
  # The experiment's gate took time to open, so the simulated front (instant release) leads;
  # the issue allows a shift of up to 0.3 in T: the best shift in [0, 0.3] is used and reported.
  shifts = np.linspace(0.0, 0.3, 31)
  errs = [np.abs(np.interp(data[sel, 0] - sh, T, Z) / data[sel, 1] - 1).max() for sh in shifts]
  best = int(np.argmin(errs))
  print(f"dam break: T shift {shifts[best]:.2f}, max front error {errs[best]:.3f} (unshifted {errs[0]:.3f})")
  assert errs[best] < 0.10, f"front error {errs[best]:.3f} even with T shift {shifts[best]:.2f}"


@pytest.mark.slow
def test_dam_break_water_stays_off_the_walls_and_unclumped(dam_break):
  """After the collapse (T = 3.4) the walls' pressure still holds every particle off the tank
  (the end-of-substep projection alone would leave them at zero clearance) and no two particles
  have collapsed onto each other. Measured 2026-12-17: 0.28 and 0.38 of a spacing."""
  sim, _, _ = dam_break
  f = sim.fluids["water"]
  x = f.positions()[0]
  dx = sim.water_model.spacing
  assert np.isfinite(x).all()
  assert wall_clearance(sim, x).min() > 0.15 * dx
  d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=2)
  np.fill_diagonal(d2, np.inf)
  assert np.sqrt(d2.min()) > 0.25 * dx


def wall_clearance(sim, x):
  d = mujoco.MjData(sim.mj_model)
  d.qpos[:] = sim.data.qpos.numpy()[0]
  mujoco.mj_kinematics(sim.mj_model, d)
  return geometry.points_clearance(sim.colliders, d, x, 1.0, sim.device)


@pytest.mark.slow
def test_sloshing_stays_out_of_walls():
  dx = 0.005
  xml = scenes.tank(0.03, 0.02, 0.04, dx, timestep=0.002,
                    extra='<config key="domain" value="-0.2 -0.2 -0.01 0.2 0.2 0.5"/>')
  sim = mjsponge.load(xml, device="cpu")
  f = sim.fluids["water"]
  x0 = f.positions()[0]
  f.set_velocities(np.array([0.4, 0.0, 0.0]) * np.cos(np.pi * x0[:, :1] / 0.06))
  worst = np.inf
  for _ in range(10):
    sim.step(50)  # 1 s in all
    x = f.positions()[0]
    worst = min(worst, wall_clearance(sim, x).min())
  assert sim.time == pytest.approx(1.0, abs=1e-3)
  assert np.isfinite(f.positions()).all()
  # the walls' pressure, not the end-of-substep projection, keeps the sloshing water off the
  # walls: measured 0.26-0.36 of a spacing at the step ends (2026-12-17)
  assert worst > 0.15 * dx, f"a particle came within {worst * 1e3:.2f} mm of a wall"


# -- a block of any size starts calm ------------------------------------------------------------


@pytest.mark.parametrize("size, spacing, quat", [
  ((0.02, 0.02, 0.015), 0.004, None),    # whole spacings: the plain grid
  ((0.02, 0.02, 0.0151), 0.004, None),   # 7.55 layers (round() gave 8, sticking out of the box)
  ((0.021, 0.019, 0.015), 0.004, None),  # 10.5 x 9.5 across, 7.5 up
  ((0.021, 0.015, 0.019), 0.004, (0.70710678, 0.70710678, 0.0, 0.0)),  # turned: the block's y is down
  ((0.0061, 0.05, 0.05), 0.0035719, None),  # the dam break's slab, 3.4 across
])
def test_block_lattice_fits_its_box(size, spacing, quat):
  size = np.array(size)
  xmat = np.eye(3)
  if quat is not None:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.array(quat))
    xmat = m.reshape(3, 3)
  up = np.array([0.0, 0.0, 1.0])
  counts, pitch, shift = fluid_lattice(size, spacing, xmat, up)
  axis = int(np.argmax(np.abs(xmat.T @ up)))
  # every particle has its mass's volume, and lateral pitches are the spacing or at most MAX_STRETCH of it
  assert np.prod(pitch) == pytest.approx(spacing**3, rel=1e-12)
  lateral = np.delete(pitch, axis)
  assert np.all(lateral >= spacing * (1 - 1e-12)) and np.all(lateral <= MAX_STRETCH * spacing)
  # inside the box: the outer particles at least half a pitch (the wall model's rest distance,
  # within the 1% slack) from every face, and none of the box left empty beyond a pitch
  lo = -0.5 * counts * pitch + shift + 0.5 * pitch
  hi = lo + (counts - 1) * pitch
  assert np.all(lo - 0.5 * pitch >= -size - 0.01 * pitch) and np.all(hi + 0.5 * pitch <= size + 0.01 * pitch)
  assert np.all(2 * size - counts * pitch < pitch)
  # across gravity the box is filled where the stretch allows; along it, the lowest layer lies
  # half a pitch above the floor
  down = np.sign((xmat.T @ up)[axis])
  floor = -down * size[axis]
  lowest = lo[axis] if down > 0 else hi[axis]
  assert abs(lowest - floor) == pytest.approx(0.5 * pitch[axis], rel=1e-9)
  for i in range(3):
    if i != axis and pitch[i] > spacing:
      assert counts[i] * pitch[i] == pytest.approx(2 * size[i], rel=1e-12)
  if np.allclose(2 * size / spacing, np.round(2 * size / spacing)):
    np.testing.assert_array_equal(pitch, spacing)  # whole sizes keep the old grid exactly


@pytest.mark.parametrize("hx, hy, depth", [(0.02, 0.02, 0.03), (0.02, 0.02, 0.04), (0.021, 0.019, 0.03)],
                         ids=["3cm", "4cm", "3cm-10.5x9.5"])
def test_a_still_pool_of_any_size_stays_still(hx, hy, depth):
  # 4 mm spacing: 7.5 layers for 3 cm (round() used to make 8, starting 1 mm above the floor, and
  # threw the pool out of its domain within 0.05 s), 10 for 4 cm; and 10.5 x 9.5 across
  dx = 0.004
  sim = mjsponge.load(scenes.tank(hx, hy, depth, dx, timestep=0.002), device="cpu")
  f = sim.fluids["water"]
  level = f.count * dx**3 / (4 * hx * hy)  # the pool's height at rest density
  sim.step(100)  # 0.2 s
  sim.check()  # nothing left the domain, no NaN
  x, v = f.positions()[0], np.linalg.norm(f.velocities()[0], axis=1)
  # measured (CPU): 0.16, 0.10 and 0.19 sqrt(g h) (single surface particles; rms 0.04-0.05);
  # the old grid: 4.4 sqrt(g h) and more
  assert v.max() < 0.3 * np.sqrt(G * level), f"max speed {v.max():.3f} m/s after 0.2 s (sqrt(g h) = {np.sqrt(G * level):.3f})"
  inside = np.all(np.abs(x[:, :2]) <= [hx, hy], axis=1) & (x[:, 2] >= 0) & (x[:, 2] <= level + dx)
  assert inside.all(), f"{(~inside).sum()} particles outside the pool's box"
  surface = top_surface(x[:, 2], dx, fluid_lattice((hx, hy, depth / 2), dx, np.eye(3), (0, 0, 1))[0][2])
  assert surface == pytest.approx(level, abs=0.25 * dx), f"free surface {surface * 1e3:.2f} mm, at rest {level * 1e3:.2f} mm"


def test_two_worlds_match_each_alone():
  xml = scenes.tank(0.02, 0.015, 0.03, 0.005, timestep=0.002)
  kick = np.array([0.0, 0.2, 0.1])
  batched = mjsponge.load(xml, nworld=2, device="cpu")
  fb = batched.fluids["water"]
  v = np.zeros((2, fb.count, 3))
  v[1] = kick
  fb.set_velocities(v)
  batched.step(30)
  for w in range(2):
    alone = mjsponge.load(xml, nworld=1, device="cpu")
    alone.fluids["water"].set_velocities(v[w : w + 1])
    alone.step(30)
    np.testing.assert_allclose(alone.fluids["water"].positions()[0], fb.positions()[w], atol=1e-6)
  assert not np.allclose(fb.positions()[0], fb.positions()[1], atol=1e-4)


def test_divergence_is_reported():
  # far too soft a fluid for the timestep: it blows up or leaves its domain, and must be reported
  xml = scenes.tank(0.02, 0.02, 0.04, 0.005, timestep=0.002,
                    extra='<config key="sound_speed" value="0.05"/><config key="cfl" value="100"/>'
                          '<config key="domain" value="-0.04 -0.04 -0.01 0.04 0.04 0.2"/>')
  sim = mjsponge.load(xml, device="cpu")
  sim.fluids["water"].set_velocities(np.array([0.0, 0.0, 4.0]))
  with pytest.raises(mjsponge.SimulationDiverged, match=r"world 0: .* at MuJoCo step \d+"):
    sim.step(200)


# -- drops hitting a solid ----------------------------------------------------------------------

DROP = """
<mujoco model="drop">
  <extension><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="0.2 0.2 0.01"/>
    <body name="water" pos="0 0 {z}">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="{s} {s} {s}"/>
        <config key="spacing" value="{dx}"/>
        <config key="sound_speed" value="10"/>
        <config key="domain" value="-0.2 -0.2 -0.01 0.2 0.2 0.4"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("n", [1, 3], ids=["lone-particle", "3x3x3-drop"])
def test_a_drop_does_not_bounce_off_the_floor(n):
  # a lone particle or a small drop falls 30 cm (2.4 m/s at impact): it spreads and stays, as
  # water does, instead of bouncing back (before 2027-01: 1.56 and 0.72 times the impact speed)
  dx, height = 0.01, 0.3
  s = 0.5 * n * dx
  sim = mjsponge.load(DROP.format(z=height + s, s=s, dx=dx), device="cpu")
  f = sim.fluids["water"]
  assert f.count == n**3
  down, up = 0.0, 0.0
  for _ in range(int((np.sqrt(2 * height / G) + 0.1) / 0.002)):
    sim.step(1)
    vz = f.velocities()[0][:, 2].mean()  # the drop's centre of mass
    down = min(down, vz)
    if f.positions()[0][:, 2].min() < 2 * dx:  # once it has reached the floor
      up = max(up, vz)
  sim.check()
  assert -down == pytest.approx(np.sqrt(2 * G * height), rel=0.05)
  assert up < 0.2 * -down, f"rebound {up:.2f} m/s after an impact at {-down:.2f} m/s"
