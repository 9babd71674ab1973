"""Sponge meets water: suction, Darcy drag, saturation, the suction reaction and the paper's scenes.

Scenes run on a 1 cm lattice (water and sponge) so that they fit a CPU; the physics targets are
the closed-form laws in docs/physics.md ("Validation").
"""

import os

import numpy as np
import pytest

import mjsponge
from scenes import pool_walls, sponge_body, wet

ROOT = os.path.dirname(os.path.dirname(__file__))
G, RHO, NU = 9.81, 1000.0, 1e-6


def _count(sim):
  return sum(v.positions().shape[1] for v in sim.fluids.values())


def _all_particles(sim):
  return np.concatenate([v.positions() for v in sim.fluids.values()], axis=1)


# -- absorption: five sponges in five pools of one scene -------------------------------------

VARIANTS = [  # (suction Pa, porosity)
  (300.0, 0.9), (600.0, 0.9), (900.0, 0.9), (600.0, 0.7), (600.0, 0.8),
]
POOL = 0.045  # inner half width, m
DEPTH = 0.02


def _pools_xml():
  geoms, bodies = [], []
  for i, (suction, phi) in enumerate(VARIANTS):
    cx = i * 0.11
    geoms.append(pool_walls(cx, 0.0, POOL, 0.06, f"w{i}_"))
    # the uptake does not depend on the sponges' stiffness: one solve per substep (`solves`), not
    # the four their stress wave asks for, keeps this fixture within CI's time (294 s with four)
    bodies.append(sponge_body(f"s{i}", f"{cx} 0 0.0401", "0.02 0.02 0.04", suction=suction, porosity=phi,
                              permeability=1e-8, iterations=4, solves=1))
    bodies.append(
      f'<body name="water{i}" pos="{cx} 0 {DEPTH / 2}"><plugin plugin="mjsponge.fluid">'
      f'<config key="size" value="{POOL} {POOL} {DEPTH / 2}"/><config key="spacing" value="0.01"/>'
      f'<config key="domain" value="-0.06 -0.06 -0.01 {0.11 * len(VARIANTS)} 0.06 0.15"/></plugin></body>'
    )
  xml = wet(geoms="".join(geoms), bodies="".join(bodies), name="pools")
  # the builder's own drop of water is not wanted here
  start = xml.index('<body name="water" ')
  return xml[:start] + xml[xml.index("</body>", start) + len("</body>"):]


@pytest.fixture(scope="module")
def pools():
  sim = mjsponge.load(_pools_xml(), device="cpu")
  n0 = _count(sim)
  x0 = {k: v.positions()[0].mean(0) for k, v in sim.sponges.items()}
  times, absorbed = [], []
  while sim.time < 2.0 - 1e-9:
    sim.step(25)
    times.append(sim.time)
    absorbed.append([sim.sponges[f"s{i}"].absorbed_mass()[0] for i in range(len(VARIANTS))])
  drift = {k: np.linalg.norm(v.positions()[0].mean(0)[:2] - x0[k][:2]) for k, v in sim.sponges.items()}
  return dict(sim=sim, n0=n0, t=np.array(times), m=np.array(absorbed), drift=drift)


@pytest.mark.slow
def test_absorption_rises_levels_off_and_is_monotone(pools):
  t, m = pools["t"], pools["m"]
  assert _count(pools["sim"]) == pools["n0"]
  early, late = m[t <= 0.1].mean(0), m[t >= 1.5].mean(0)
  for i in range(len(VARIANTS)):
    assert late[i] > early[i] + 5 * 1e-3, f"sponge {VARIANTS[i]} took up no water ({early[i]:.4f} -> {late[i]:.4f} kg)"
    # levels off: the mean over the last half second is within 10% of what was taken up of the
    # mean over the half second before. The absorbed mass counts 1 g particles at the sponge's
    # faces, which come and go by +-2 particles on the plateau (measured 28-33 g for sponge 0
    # from 0.3 s on), so single samples (their range over the last half second, as this test
    # once used) cannot tell a plateau from a slow rise: that range is noise and sat at the bound
    before, last = m[(t >= 1.0) & (t < 1.5), i], m[t >= 1.5, i]
    assert abs(last.mean() - before.mean()) < 0.1 * (late[i] - m[0, i]) + 2e-3, (
      f"sponge {VARIANTS[i]} still absorbing: {before} then {last}"
    )
  # more suction holds more water (porosity 0.9): variants 0, 1, 2
  assert late[0] < late[1] < late[2], late
  # more porosity holds more water (suction 600): variants 3 (0.7), 4 (0.8), 1 (0.9)
  assert late[3] < late[4] < late[1], late


@pytest.mark.slow
def test_sponge_standing_in_water_stays_put(pools):
  # horizontal drift of each sponge's centroid over 2 s: under 10% of its largest half extent
  for name, d in pools["drift"].items():
    assert d < 0.1 * 0.04, f"{name} drifted {d * 1e3:.2f} mm"


# -- saturation and the pore fill ---------------------------------------------------------------


def test_saturation_is_known_at_load_and_after_reset():
  xml = wet(bodies=sponge_body("wet", "0 0 0.0301", "0.02 0.02 0.02", saturation=1, suction=1000)
                   + sponge_body("dry", "0.1 0 0.0301", "0.02 0.02 0.02"), name="sat_at_load")
  sim = mjsponge.load(xml, device="cpu")
  wet0, dry0 = sim.sponges["wet"].saturation(), sim.sponges["dry"].saturation()
  # what the first substep computes, up to the motion of one substep. Full pores read full at the
  # faces too: the reading is over the share of each node's kernel inside the sponge (before
  # 2026-12-22, third session, face nodes of a full sponge read about a half and it sucked in water
  # past its pores). 1 cm water samples the pores coarsely, so single nodes scatter.
  surface = sim.sponges["wet"].block.lattice.surface_nodes
  assert wet0.mean() > 0.9, f"a sponge started full reads saturation {wet0.mean():.2f} before the first step"
  assert wet0[0, surface].mean() > 0.9, f"its faces read {wet0[0, surface].mean():.2f}"
  assert dry0.max() == 0.0
  sim.step(1)
  np.testing.assert_allclose(sim.sponges["wet"].saturation().mean(), wet0.mean(), atol=0.03)
  sim.step(20)
  sim.reset()
  np.testing.assert_allclose(sim.sponges["wet"].saturation(), wet0, atol=1e-6)


def test_rest_coverage_is_the_kernel_share_inside_the_sponge():
  """A node's rest coverage (the lattice's kernel sum of node volumes, which the saturation divides
  by) is the share of its kernel inside the sponge: one deep inside, a half at a face, an eighth at
  a corner. Measured (10 x 10 x 8 cm box, 1 cm lattice, h = 2 cm): 0.999, 0.509, 0.132."""
  xml = wet(bodies=sponge_body("big", "0 0 0.0501", "0.05 0.05 0.04"), name="coverage")
  sim = mjsponge.load(xml, device="cpu")
  b = sim.sponges["big"].block
  c = sim.pores.nodes.coverage.numpy()[b.start : b.stop]
  rest = sim.sponge_model.rest[b.start : b.stop]
  lo, hi = rest.min(0), rest.max(0)
  h = float(sim.water_model.params.h)
  far = (rest - lo > h) & (hi - rest > h)  # per axis: farther than the kernel from both faces
  on = np.isclose(rest, lo, atol=1e-4) | np.isclose(rest, hi, atol=1e-4)
  inner, face, corner = far.all(1), (on.sum(1) == 1) & (far.sum(1) == 2), on.sum(1) == 3
  assert inner.sum() > 100 and face.sum() > 100 and corner.sum() == 8
  np.testing.assert_allclose(c[inner].mean(), 1.0, rtol=0.02)
  np.testing.assert_allclose(c[face].mean(), 0.5, rtol=0.05)
  np.testing.assert_allclose(c[corner].mean(), 0.125, rtol=0.1)


def test_pore_water_fills_the_free_pore_space():
  """A full sponge starts with porosity x volume of water, and one half inside the jaws of its
  holder with that of its free half only: the jaws' half holds solid, not water. Measured: 180 and
  90 particles of 1 cm water for 194.4 and 97.2 (the nearest even grid; 6 x 6 x 6 would be 216);
  before the target left out the jaws, the held sponge got 72 (its grid was chosen for the whole
  sponge, then the jaws' particles removed)."""
  holder = '<body name="holder" pos="-0.17 0 0.2"><geom name="holder" type="box" size="0.03 0.05 0.05"/></body>'
  xml = wet(bodies=sponge_body("free", "0 0 0.0301", "0.03 0.03 0.03", saturation=1)
                   + holder + sponge_body("held", "-0.14 0 0.2", "0.03 0.03 0.03", saturation=1, pin="holder"),
            water_pos="0.15 0 0.005", name="pore_fill")
  sim = mjsponge.load(xml, device="cpu")
  dx = 0.01
  free_pores = 0.9 * 0.06**3 / dx**3  # the default porosity x the cube, in particles
  free, held = sim.fluids["free:pores"], sim.fluids["held:pores"]
  assert abs(free.count / free_pores - 1) < 0.1, f"{free.count} particles for {free_pores:.1f} of pore space"
  assert abs(held.count / (0.5 * free_pores) - 1) < 0.1, f"{held.count} particles for {0.5 * free_pores:.1f} of free pore space"
  # none starts in the jaws or on their face (x < -0.14)
  assert held.positions()[0][:, 0].min() > -0.14 + 0.25 * dx


# -- Darcy drainage through a pinned saturated slab --------------------------------------------


def _darcy_xml():
  geoms, bodies = [], []
  for i, k in enumerate((1e-9, 1e-10)):
    cx = i * 0.15
    bodies.append(
      f'<body name="frame{i}" pos="{cx} 0 0.1">'
      f'<geom name="px{i}a" type="box" pos="-0.035 0 0" size="0.01 0.04 0.03"/>'
      f'<geom name="px{i}b" type="box" pos="0.035 0 0" size="0.01 0.04 0.03"/></body>'
    )
    bodies.append(sponge_body(f"slab{i}", f"{cx} 0 0.1", "0.04 0.03 0.02", suction=0, permeability=k, saturation=1,
                              young=1e6, pin=f"frame{i}", iterations=4))
  return wet(geoms="".join(geoms), bodies="".join(bodies), water_pos="-0.2 0 0.005", name="darcy",
             domain="-0.25 -0.1 -0.01 0.25 0.1 0.2")


@pytest.mark.slow
def test_darcy_drainage_velocity():
  sim = mjsponge.load(_darcy_xml(), device="cpu")
  n0 = _count(sim)
  speeds = [[], []]
  while sim.time < 0.2 - 1e-9:
    sim.step(5)
    if sim.time < 0.05:
      continue
    for i in range(2):
      view = sim.fluids[f"slab{i}:pores"]
      x, v = view.positions()[0], view.velocities()[0]
      # interior particles only: more than one kernel support from the slab's faces
      c = np.array([i * 0.15, 0.0, 0.1])
      inner = np.all(np.abs(x - c) < np.array([0.025, 0.01, 0.01]), 1)
      speeds[i].append(-v[inner, 2].mean())
  assert _count(sim) == n0
  for i, k in enumerate((1e-9, 1e-10)):
    expect = k * G / (NU * 0.9)
    got = np.mean(speeds[i])
    assert abs(got - expect) < 0.2 * expect, f"K={k}: {got:.5f} m/s, Darcy {expect:.5f}"
  ratio = np.mean(speeds[0]) / np.mean(speeds[1])
  assert 7 < ratio < 13, ratio


# -- squeezing a saturated sponge between plates -----------------------------------------------


def _squeeze_xml():
  bodies = []
  for i, k in enumerate((1e-9, 1e-10)):
    cx = i * 0.15
    bodies.append(f'<body name="plate{i}" mocap="true" pos="{cx} 0 0.0451"><geom type="box" size="0.05 0.05 0.005"/></body>')
    bodies.append(sponge_body(f"s{i}", f"{cx} 0 0.0201", "0.03 0.03 0.02", suction=3000, permeability=k, saturation=1,
                              young=1e4, poisson=0.05, iterations=4))
  # suction 3000 Pa holds a 4 cm sponge nearly full against gravity (p_c / (rho g) = 0.3 m), so
  # squeezing expels water instead of moving it into a drained top; open-cell foam barely bulges when squeezed (Poisson ratio near 0), so its pores really shrink;
  # stiffer water than the default (10 sqrt(2 g H) of a 1 cm puddle): squeezing must not just compress it
  return wet(bodies="".join(bodies), water_pos="-0.15 0 0.005", name="squeeze", domain="-0.5 -0.5 -0.01 0.6 0.5 0.6",
             fluid_extra='<config key="sound_speed" value="10"/>')


@pytest.fixture(scope="module")
def squeeze():
  sim = mjsponge.load(_squeeze_xml(), device="cpu")
  n0 = _count(sim)
  travel_total, speed = 0.024, 0.12  # to 40% of the 4 cm thickness in 0.2 s
  mocap0 = sim.data.mocap_pos.numpy().copy()
  rec = {"t": [], "travel": [], "m": []}
  # the filled pores settle first (a few particles at the faces find their place outside)
  sim.step(round(0.1 / sim.timestep))
  m0 = [sim.sponges[f"s{i}"].absorbed_mass()[0] for i in range(2)]
  t0 = sim.time
  k = 0
  while sim.time - t0 < travel_total / speed + 0.6 - 1e-9:
    # the plates move every step: a mocap body jumps, and a jump of a millimetre into a saturated
    # sponge is an impact, not a squeeze
    travel = min(speed * (sim.time - t0), travel_total)
    mp = mocap0.copy()
    mp[..., 2] -= travel
    sim.data.mocap_pos.assign(mp)
    sim.step(1)
    k += 1
    if k % 5 == 0:
      rec["t"].append(sim.time - t0)
      rec["travel"].append(travel)
      rec["m"].append([sim.sponges[f"s{i}"].absorbed_mass()[0] for i in range(2)])
  return dict(sim=sim, n0=n0, m0=np.array(m0), **{k: np.array(v) for k, v in rec.items()})


@pytest.mark.slow
def test_squeezed_sponge_loses_water_slower_when_less_permeable(squeeze):
  assert _count(squeeze["sim"]) == squeeze["n0"]
  m0, m, t = squeeze["m0"], squeeze["m"], squeeze["t"]
  lost_end = 1.0 - m[-1] / m0
  assert lost_end[0] >= 0.5, f"the permeable sponge kept {m[-1, 0]:.4f} of {m0[0]:.4f} kg"
  early = np.argmin(np.abs(t - 0.3))
  lost_early = 1.0 - m[early] / m0
  assert lost_early[0] > 0.2, f"the permeable sponge lost only {lost_early[0]:.2f} in the first 0.3 s"
  assert lost_early[1] < lost_early[0] - 0.05, f"after 0.3 s: lost {lost_early}"


# -- momentum of water + sponge in a closed box, no gravity ------------------------------------


def _box_xml():
  walls = []
  for i, (p, s) in enumerate((("-0.06 0 0", "0.005 0.065 0.065"), ("0.06 0 0", "0.005 0.065 0.065"),
                              ("0 -0.06 0", "0.065 0.005 0.065"), ("0 0.06 0", "0.065 0.005 0.065"),
                              ("0 0 -0.06", "0.065 0.065 0.005"), ("0 0 0.06", "0.065 0.065 0.005"))):
    walls.append(f'<geom name="b{i}" type="box" pos="{p}" size="{s}" density="200"/>')
  box = f'<body name="box" pos="0 0 0.2"><freejoint/>{"".join(walls)}</body>'
  sp = sponge_body("sponge", "0.02 0 0.2", "0.02 0.02 0.02", iterations=4, saturation=0.5)
  return wet(bodies=box + sp, water_pos="-0.03 0 0.2", water_size="0.02 0.05 0.05", gravity="0 0 0",
             domain="-0.2 -0.2 0 0.2 0.2 0.4", name="closed_box")


@pytest.mark.slow
def test_momentum_of_water_sponge_and_box_is_conserved():
  sim = mjsponge.load(_box_xml(), device="cpu")
  n0 = _count(sim)
  w = sim.fluids["water"]
  w.set_velocities(np.array([0.3, 0.1, 0.0]))
  mjm = sim.mj_model
  box = mjm.body("box").id
  mbox = mjm.body_subtreemass[box]
  node_m = sim.sponge_model.nodes.mass.numpy()[0]

  def momentum():
    p = sum(v.particle_mass * v.velocities()[0].sum(0) for v in sim.fluids.values())
    p = p + (node_m[:, None] * sim.sponges["sponge"].velocities()[0]).sum(0)
    return p + mbox * sim.data.qvel.numpy()[0, :3]

  p0 = momentum()
  for _ in range(10):
    sim.step(10)
    p = momentum()
    assert np.linalg.norm(p - p0) < 0.01 * np.linalg.norm(p0), (p, p0)
  assert _count(sim) == n0


# -- the wet weight a holder carries -----------------------------------------------------------


def _hang_xml():
  holder = (
    '<body name="holder" pos="0 0 0.3"><joint name="lift" type="slide" axis="0 0 1" damping="5"/>'
    '<geom name="holder" type="box" size="0.04 0.04 0.006" density="8000"/></body>'
  )
  plates = "".join(
    f'<body name="squeeze{i}" mocap="true" pos="{s * 0.045} 0 0.2765"><geom type="box" size="0.01 0.05 0.0165"/></body>'
    for i, s in enumerate((-1, 1))
  )
  sp = sponge_body("sponge", "0 0 0.28", "0.03 0.03 0.02", pin="holder", saturation=1, suction=1000, iterations=6,
                   damping=5)
  act = '<actuator><position name="lift" joint="lift" kp="2000" kv="20"/></actuator>'
  # the plates reach up to the holder: keep MuJoCo from letting them carry it
  act += '<contact><exclude body1="holder" body2="squeeze0"/><exclude body1="holder" body2="squeeze1"/></contact>'
  # a basin catches what is squeezed out: dropped 0.26 m it lands at ~2.3 m/s and splashes (over
  # 0.1 m walls, and on an open floor out of the domain), so the walls are tall and the domain wide
  return wet(geoms=pool_walls(0, 0, 0.12, 0.2, "basin"), bodies=holder + plates + sp, actuators=act, name="wet_hang",
             domain="-0.5 -0.5 -0.01 0.5 0.5 0.5")


@pytest.mark.slow
def test_wet_weight_on_the_holder_and_squeezing_lightens_it():
  sim = mjsponge.load(_hang_xml(), device="cpu")
  n0 = _count(sim)
  sp = sim.sponges["sponge"]
  mbody = sim.mj_model.body("holder").mass[0]

  def settle_force(seconds):
    forces = []
    end = sim.time + seconds
    while sim.time < end - 1e-9:
      sim.step(5)
      forces.append(sim.data.actuator_force.numpy()[0, 0])
    return np.mean(forces[-20:])

  f_wet = settle_force(0.6)
  absorbed = sp.absorbed_mass()[0]
  assert absorbed > 0.5 * sp.volume()[0] * 0.9 * RHO * 0.5, f"the sponge kept only {absorbed:.4f} kg"
  # weighed against the wet sponge's own weight (~110 g under a 614 g holder), not the total. The
  # full sponge drips (the retention curve holds nothing at saturation 1) and drops hang under
  # its bottom face on suction: the holder carries them too, so they count with the water inside
  # (particles within a water spacing of the sponge's box, moving with it)
  x = _all_particles(sim)[0]
  v = np.concatenate([f.velocities() for f in sim.fluids.values()], axis=1)[0]
  nodes = sp.positions()[0]
  gap = np.maximum(np.maximum(nodes.min(0) - x, x - nodes.max(0)), 0.0)
  hanging = (np.linalg.norm(gap, axis=1) > 0.0) & (np.linalg.norm(gap, axis=1) < 0.01) & (np.linalg.norm(v, axis=1) < 0.1)
  carried = absorbed + hanging.sum() * sim.fluids["water"].particle_mass
  load, expect = f_wet - mbody * G, (sp.mass()[0] + carried) * G
  assert abs(load - expect) < 0.05 * expect, f"holder carries {load:.3f} N of the wet sponge's {expect:.3f} N ({hanging.sum()} drops hang)"
  # squeeze from the sides, over the whole height below the holder, to a third of the width: the
  # pores left hold less than the sponge carried, so water must leave and the holder's load falls
  mocap0 = sim.data.mocap_pos.numpy().copy()
  steps = 0
  while steps < 150:
    travel = min(0.04 * steps / 100.0, 0.025)
    mp = mocap0.copy()
    mp[0, 0, 0] += travel
    mp[0, 1, 0] -= travel
    sim.data.mocap_pos.assign(mp)
    sim.step(2)
    steps += 1
  f_squeezed = settle_force(0.2)
  assert sp.absorbed_mass()[0] < 0.8 * absorbed, f"absorbed {absorbed:.4f} -> {sp.absorbed_mass()[0]:.4f} kg"
  assert f_squeezed < f_wet - 0.3 * (absorbed - sp.absorbed_mass()[0]) * G, (f_wet, f_squeezed)
  assert _count(sim) == n0


# -- the paper's scenes ------------------------------------------------------------------------


@pytest.mark.slow
def test_plate_keeps_the_wet_sponge_below_it():
  # squish_planes_wet.xml (the README's demo): edge nodes under the 1 cm plate were thrown across
  # it within a substep at ~30% compression and ended on top of it
  sim = mjsponge.load(os.path.join(ROOT, "models", "squish_planes_wet.xml"), device="cpu")
  sp = sim.sponges["sponge"]
  mocap0 = sim.data.mocap_pos.numpy().copy()
  worst = -1.0
  while sim.time < 0.45 - 1e-9:
    mp = mocap0.copy()
    mp[..., 2] -= min(0.04 * sim.time, 0.024)
    sim.data.mocap_pos.assign(mp)
    sim.step(1)
    if round(sim.time / sim.timestep) % 10 == 0:
      plate_bottom = mp[0, 0, 2] - 0.005
      worst = max(worst, sp.positions()[0][:, 2].max() - plate_bottom)
  assert worst < 0.1 * 0.01, f"a node got {worst * 1e3:.1f} mm above the plate's lower face"


@pytest.mark.slow
def test_dam_break_carries_the_sponge_downstream():
  sim = mjsponge.load(os.path.join(ROOT, "models", "dam_break_sponge.xml"), device="cpu")
  n0 = _count(sim)
  sp = sim.sponges["sponge"]
  x0 = sp.positions()[0]
  length = np.ptp(x0[:, 0])
  vol0 = sp.volume()[0]
  centre = []
  while sim.time < 0.4 - 1e-9:
    sim.step(10)
    centre.append(sp.positions()[0][:, 0].mean())
  # the front (about 2 sqrt(g H) = 2.8 m/s) reaches the sponge at ~0.1 s and sweeps it along to
  # the far end of the channel, 0.3 m downstream: far more than its own length
  moved = max(centre) - x0[:, 0].mean()
  assert moved >= 3 * length, f"the sponge moved {moved:.3f} m, its length is {length:.3f} m"
  assert np.ptp(sp.positions()[0][:, 1]) < 0.1, "the sponge left the channel"
  assert abs(sp.volume()[0] - vol0) < 0.3 * vol0, "the sponge was crushed or torn"
  assert _count(sim) == n0


@pytest.mark.slow
def test_wringing_releases_water():
  """World 0 is wrung half a turn, world 1 held still: the wrung sponge loses more water than the
  held one by at least half the pore space the twist took (the held world is the control for
  what drips from both). Measured 2026-12-22 (third session): wrung 325 -> 256 g, held 325 ->
  264 g, the twist took 10.2 g of pore space (2.5% of the volume), so 8 g of it left. Before the
  saturation was read over the kernel's share inside the sponge, the wrung world held as much as
  the held one (264 against 260 g at 1.2 s), and with one world the test measured only the drip
  (27% on the trimmed lattice); it was a strict xfail until then."""
  sim = mjsponge.load(os.path.join(ROOT, "models", "wring.xml"), nworld=2, device="cpu")
  sp = sim.sponges["sponge"]
  sim.step(100)  # let it settle
  before, vol0 = sp.absorbed_mass(), sp.volume()
  ctrl = np.zeros((2, 2), dtype=np.float32)
  steps = int(round(1.0 / sim.timestep))
  for k in range(steps):
    a = 0.5 * np.pi * min(1.0, (k + 1) / (0.7 * steps))
    ctrl[0] = (a, -a)
    sim.data.ctrl.assign(ctrl)
    sim.step(1)
  qpos = sim.data.qpos.numpy()
  assert qpos[0, 0] - qpos[0, 1] > 0.8 * np.pi, f"the grips turned only {np.degrees(qpos[0, 0] - qpos[0, 1]):.0f} degrees"
  assert abs(qpos[1, 0] - qpos[1, 1]) < 0.05, "the held world's grips turned"
  after, vol = sp.absorbed_mass(), sp.volume()
  rho = float(sim.water_model.values["density"][0])
  taken = sp.block.config["porosity"] * rho * ((vol0[0] - vol[0]) - (vol0[1] - vol[1]))
  lost = before - after
  assert taken > 0, f"the twist took no pore space: volumes {vol0} -> {vol} m^3"
  assert lost[0] - lost[1] >= 0.5 * taken, (
    f"wrung {before[0] * 1e3:.1f} -> {after[0] * 1e3:.1f} g, held {before[1] * 1e3:.1f} -> {after[1] * 1e3:.1f} g; "
    f"the twist took {taken * 1e3:.1f} g of pore space")


@pytest.mark.parametrize(
  "xml, words",
  [
    # the sponge lies outside an explicit fluid domain: the water it would hold could not follow it
    (wet(bodies=sponge_body("far", "0.5 0 0.03", "0.02 0.02 0.02"), name="far_sponge"), ("far", "domain")),
    # a water block outside the domain
    (wet(water_pos="0.5 0 0.005", name="far_water"), ("water", "domain")),
    # a wet sponge needs a fluid block for the water's material
    (
      '<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension><worldbody>'
      + sponge_body("dry_scene", "0 0 0.03", "0.02 0.02 0.02", saturation=0.5)
      + "</worldbody></mujoco>",
      ("dry_scene", "saturation"),
    ),
    # a wet sponge held wholly inside its holder's geom has no pore space for water
    (
      wet(bodies='<body name="jaws" pos="0 0 0.2"><geom type="box" size="0.03 0.03 0.03"/></body>'
                 + sponge_body("engulfed", "0 0 0.2", "0.02 0.02 0.02", saturation=1, pin="jaws"),
          water_pos="0.15 0 0.005", name="engulfed"),
      ("engulfed", "saturation", "outside solid geoms"),
    ),
  ],
)
def test_scene_errors_name_the_body_and_key(xml, words):
  with pytest.raises(mjsponge.ConfigError) as err:
    mjsponge.load(xml, device="cpu")
  for w in words:
    assert w in str(err.value), str(err.value)


def test_water_in_tets_counts_what_lies_inside_the_surface():
  """The environments' absorbed water (`pores.WaterInTets`: particles lying in the sponge's
  deformed tets, on the device) against `SpongeView.absorbed_mass()` (winding number of the
  surface mesh, on the host), in two worlds of the wet sponge under the ball, one of them lifted
  1 cm: the same particles within two (a particle on a face may fall either way), and the pool
  outside not counted."""
  import warp as wp

  from mjsponge.couplings.pores import WaterInTets
  from mjsponge.water import model as water_model

  sim = mjsponge.load(os.path.join(ROOT, "models", "ball_on_wet_sponge.xml"), nworld=2, device="cpu")
  view = next(iter(sim.sponges.values()))
  x = view.positions()
  x[1, :, 2] += 0.01  # world 1's sponge lifted 1 cm out of part of its water: the worlds differ
  view.set_positions(x)
  sim.step(15)
  inside = WaterInTets(sim, view.block)
  pm = water_model.particle_mass(sim.water_model, sim.nworld)
  out_d = wp.zeros(sim.nworld, dtype=float, device=sim.device)
  inside.launch(out_d, wp.array(pm.astype(np.float32), dtype=float, device=sim.device))
  got, counted = out_d.numpy(), view.absorbed_mass()
  total = sim.water_model.n * pm
  print(f"in tets {got * 1e3} g, inside the surface {counted * 1e3} g, all water {total * 1e3} g")
  assert (counted > 0.5 * total).all() and (total - counted > 5 * pm).all(), (counted, total)  # some water outside
  assert abs(counted[1] - counted[0]) > 5 * pm.max(), counted  # a miscount across worlds would show
  np.testing.assert_allclose(got, counted, atol=2.01 * pm.max())


TWO_WET = """<mujoco><extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.5 0.01"/>
    <body name="small" pos="-0.05 0 0.0301">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.03 0.03 0.03"/><config key="spacing" value="0.01"/>
        <config key="saturation" value="1"/><config key="suction" value="300"/><config key="iterations" value="4"/>
      </plugin>
    </body>
    <body name="large" pos="0.05 0 0.0301">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.05 0.04 0.03"/><config key="spacing" value="0.01"/>
        <config key="saturation" value="1"/><config key="suction" value="300"/><config key="iterations" value="4"/>
      </plugin>
    </body>
    <body name="water" pos="0 0.09 0.005">
      <plugin plugin="mjsponge.fluid">
        <config key="size" value="0.03 0.02 0.005"/><config key="spacing" value="0.01"/>
        <config key="domain" value="-0.14 -0.14 -0.01 0.14 0.14 0.2"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>"""


def test_water_in_tets_counts_each_sponge_of_a_scene_apart():
  """`WaterInTets` for the second sponge of a scene (its nodes start after the first's) against the
  winding-number count of each sponge: each sponge's own water, none of its neighbour's."""
  import warp as wp

  from mjsponge.couplings.pores import WaterInTets
  from mjsponge.water import model as water_model

  sim = mjsponge.load(TWO_WET, device="cpu")
  sim.step(5)
  pm = water_model.particle_mass(sim.water_model, sim.nworld)
  got = {}
  for name in ("small", "large"):
    view = sim.sponges[name]
    out_d = wp.zeros(sim.nworld, dtype=float, device=sim.device)
    WaterInTets(sim, view.block).launch(out_d, wp.array(pm.astype(np.float32), dtype=float, device=sim.device))
    got[name] = (out_d.numpy()[0], view.absorbed_mass()[0], view.block.start)
  print({k: (f"{a * 1e3:.1f} g in tets", f"{b * 1e3:.1f} g inside", f"first node {s}") for k, (a, b, s) in got.items()})
  assert got["large"][2] > 0  # the second sponge's nodes do not start at 0
  assert got["large"][1] > 1.5 * got["small"][1] > 10 * pm[0], got  # the two hold clearly different water
  for a, b, _ in got.values():
    assert abs(a - b) <= 2.01 * pm[0], got
