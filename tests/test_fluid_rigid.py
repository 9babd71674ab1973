"""Water pushing on MuJoCo bodies: buoyancy, righting torque, sinking, Newton's third law.

Every scene runs at a 2 ms MuJoCo timestep: the bodies feel the water within the step
(`mjsponge.couplings.bodies`), so light ones float without buzzing.
"""

import mujoco
import numpy as np
import pytest

import mjsponge

import scenes

DX = 0.005
HALF_Z = 0.0125
DT = 0.002  # s, MuJoCo timestep of every scene here
POOL_EXTRA = ('<config key="artificial_viscosity" value="0.05"/>'
              '<config key="domain" value="-0.08 -0.06 -0.01 0.08 0.06 0.3"/>')


def surface_far_from(x, xc, dx, layers):
  far = np.abs(x[:, 0] - xc) > 0.035
  return float(np.percentile(x[far, 2], 100.0 * (1.0 - 0.5 / layers))) + 0.5 * dx


@pytest.fixture(scope="module")
def floating():
  """World 0: a 2:2:1 box of density 500 dropped flat; world 1: the same box tilted by 20 degrees."""
  body = scenes.box_body("floater", "0 0 0.0545", f"0.025 0.025 {HALF_Z}", 500)
  xml = scenes.tank(0.06, 0.04, 0.04, DX, bodies=body, timestep=DT, extra=POOL_EXTRA)
  sim = mjsponge.load(xml, nworld=2, device="cpu")
  q = sim.data.qpos.numpy()
  a = np.radians(20.0)
  q[1, 3:7] = [np.cos(a / 2), np.sin(a / 2), 0.0, 0.0]
  q[1, 2] += 0.006  # the tilted box's corner starts above the water too
  sim.data.qpos.assign(q)
  sim.step(round(0.8 / DT))  # to settle
  samples = []
  for _ in range(8):  # then average 0.4 s
    sim.step(round(0.05 / DT))
    q = sim.data.qpos.numpy()
    x = sim.fluids["water"].positions()
    sub = [(surface_far_from(x[w], q[w, 0], DX, 8) - (q[w, 2] - HALF_Z)) / (2 * HALF_Z) for w in range(2)]
    tilt = [np.degrees(2 * np.arccos(min(1.0, abs(q[w, 3])))) for w in range(2)]
    samples.append(sub + tilt)
  return np.array(samples)


@pytest.mark.slow
def test_light_box_floats_half_submerged(floating):
  sub = floating[:, 0].mean()
  assert sub == pytest.approx(0.5, abs=0.05), f"submerged fraction {sub:.3f}"


@pytest.mark.slow
def test_tilted_box_turns_upright(floating):
  tilt = floating[:, 3].mean()
  assert tilt < 5.0, f"still tilted by {tilt:.1f} degrees (released at 20)"


@pytest.fixture(scope="module")
def light_lid():
  """A 5 g lid (5 x 5 x 0.4 cm, density 500) on a 4 cm pool: 2 mm draught, 40 particles' mass."""
  half_z = 0.002
  body = scenes.box_body("lid", f"0 0 {0.04 + half_z + 0.002}", f"0.025 0.025 {half_z}", 500)
  sim = mjsponge.load(scenes.tank(0.06, 0.04, 0.04, DX, bodies=body, timestep=DT, extra=POOL_EXTRA), device="cpu")
  lid = sim.mj_model.body("lid").id
  sim.step(round(0.6 / DT))  # to settle
  draught, vz, force, surface_vz = [], [], [], []
  for i in range(round(0.2 / DT)):  # then every step for 0.2 s
    sim.step(1)
    vz.append(sim.data.qvel.numpy()[0, 2])
    force.append(sim.body_wrench()[0, lid, 2])
    if i % 5 == 0:
      x, v = sim.fluids["water"].positions()[0], sim.fluids["water"].velocities()[0]
      z = sim.data.qpos.numpy()[0, 2]
      draught.append(surface_far_from(x, 0.0, DX, 8) - (z - half_z))
      top = (np.abs(x[:, 0]) > 0.035) & (x[:, 2] > 0.04 - DX)
      surface_vz.append(np.sqrt(np.mean(v[top, 2] ** 2)))
  weight = sim.mj_model.body_mass[lid] * 9.81
  exact = sim.mj_model.body_mass[lid] / (1000.0 * 0.05 * 0.05)
  rms = lambda a: float(np.sqrt(np.mean(np.square(a))))
  return dict(draught=np.mean(draught), exact=exact, weight=weight, force=np.array(force), vz=rms(vz),
              surface_vz=rms(surface_vz))


@pytest.mark.slow
def test_light_lid_floats_at_its_draught(light_lid):
  # a tenth of a particle spacing is what the surface estimate resolves (0.5 ms steps: 1.54 mm)
  d, exact = light_lid["draught"], light_lid["exact"]
  assert abs(d - exact) < 0.1 * DX, f"draught {d * 1e3:.2f} mm, Archimedes {exact * 1e3:.2f} mm"
  # the water carries the lid's weight on average, step by step
  f, w = light_lid["force"], light_lid["weight"]
  assert f.mean() == pytest.approx(w, rel=0.05), f"water holds {f.mean():.4f} N of {w:.4f} N"


@pytest.mark.slow
def test_light_lid_does_not_buzz(light_lid):
  # Coupled once per step, it shook at 41 mm/s with the water's force swinging by 2.5 times its
  # weight from step to step (0.0059 N, 12%, now); now it rides the pool's own surface motion
  # (the pool still rings, ~5 mm/s at its surface after 0.8 s, so the lid cannot be stiller)
  f, w = light_lid["force"], light_lid["weight"]
  assert f.std() < 0.2 * w, f"the water's force on the lid swings by {f.std():.4f} N per step, weight {w:.4f} N"
  assert light_lid["vz"] < light_lid["surface_vz"], (
    f"lid {light_lid['vz'] * 1e3:.1f} mm/s, the water's surface {light_lid['surface_vz'] * 1e3:.1f} mm/s")


@pytest.mark.slow
def test_heavy_box_sinks_to_the_bottom():
  body = scenes.box_body("sinker", "0 0 0.058", "0.02 0.02 0.01", 2000)
  xml = scenes.tank(0.05, 0.04, 0.04, DX, bodies=body, timestep=DT,
                    extra='<config key="domain" value="-0.4 -0.4 -0.01 0.4 0.4 0.8"/>')
  sim = mjsponge.load(xml, device="cpu")
  z0 = sim.data.qpos.numpy()[0, 2] - 0.01
  sim.step(round(0.6 / DT))
  z_bottom = sim.data.qpos.numpy()[0, 2] - 0.01
  # SPH resolves no film thinner than a particle: the box may rest on one particle layer
  assert z0 > 0.04, "the box must start above the water"
  assert z_bottom < DX, f"box bottom still {z_bottom * 1e3:.1f} mm above the floor"


CLOSED_BOX = """
<mujoco>
  <extension><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002" gravity="0 0 0"/>
  <worldbody>
    <body name="box" pos="0 0 0.1">
      <freejoint/>
      <geom type="box" pos="-0.035 0 0" size="0.005 0.04 0.04" density="500"/>
      <geom type="box" pos="0.035 0 0" size="0.005 0.04 0.04" density="500"/>
      <geom type="box" pos="0 -0.035 0" size="0.03 0.005 0.04" density="500"/>
      <geom type="box" pos="0 0.035 0" size="0.03 0.005 0.04" density="500"/>
      <geom type="box" pos="0 0 -0.035" size="0.03 0.03 0.005" density="500"/>
      <geom type="box" pos="0 0 0.035" size="0.03 0.03 0.005" density="500"/>
    </body>
    <body name="water" pos="0 0 0.1">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.02 0.02 0.02"/>
        <config key="spacing" value="0.005"/>
        <config key="sound_speed" value="8"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>
"""


def total_momentum(sim):
  f = sim.fluids["water"]
  x, v = f.positions()[0], f.velocities()[0]
  m = f.particle_mass
  p = m * v.sum(0)
  L = m * np.cross(x, v).sum(0)
  d = mujoco.MjData(sim.mj_model)
  d.qpos[:] = sim.data.qpos.numpy()[0]
  d.qvel[:] = sim.data.qvel.numpy()[0]
  mujoco.mj_forward(sim.mj_model, d)
  mujoco.mj_subtreeVel(sim.mj_model, d)
  b = 1
  mass = sim.mj_model.body_subtreemass[b]
  com, vcom = d.subtree_com[b], d.subtree_linvel[b]
  p = p + mass * vcom
  L = L + d.subtree_angmom[b] + mass * np.cross(com, vcom)
  return p, L


@pytest.mark.slow
def test_newtons_third_law_in_a_closed_box():
  sim = mjsponge.load(CLOSED_BOX, device="cpu")
  f = sim.fluids["water"]
  x = f.positions()[0]
  spin = np.cross(np.array([0.0, 0.0, 8.0]), x - np.array([0.0, 0.0, 0.1]))
  f.set_velocities(np.array([0.3, 0.1, 0.0]) + spin)
  p0, L0 = total_momentum(sim)
  sim.step(100)
  p1, L1 = total_momentum(sim)
  box_v = sim.data.qvel.numpy()[0, :3]
  assert np.linalg.norm(box_v) > 0.05, "the water never pushed the box"
  assert np.linalg.norm(p1 - p0) < 0.01 * np.linalg.norm(p0), f"linear momentum {p0} -> {p1}"
  assert np.linalg.norm(L1 - L0) < 0.01 * np.linalg.norm(L0), f"angular momentum {L0} -> {L1}"


def test_user_xfrc_applied_is_preserved():
  sim = mjsponge.load(CLOSED_BOX, nworld=2, device="cpu")
  user = np.zeros((2, sim.mj_model.nbody, 6), dtype=np.float32)
  user[0, 1, :3] = [0.5, 0.0, 0.0]  # world 0 pushes the box along x; world 1 does not
  sim.data.xfrc_applied.assign(user)
  sim.fluids["water"].set_velocities(np.array([0.0, 0.2, 0.0]))
  sim.step(20)
  np.testing.assert_array_equal(sim.data.xfrc_applied.numpy(), user)
  v = sim.data.qvel.numpy()
  mass = sim.mj_model.body_subtreemass[1]
  # the user's force acts on top of the water's push: the x velocities differ by F t / M
  assert v[0, 0] - v[1, 0] == pytest.approx(0.5 * sim.time / mass, rel=0.05)
