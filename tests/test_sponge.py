"""The dry sponge: lattice colouring, SBD/XPBD solver, contacts, batching."""

import os
from typing import Optional

import numpy as np
import pytest

import mjsponge
from mjsponge.sponge import lattice, shapes, solver as sponge_solver
from mjsponge.sponge import model as sponge

ROOT = os.path.dirname(os.path.dirname(__file__))


def _check_colouring(lat):
  assert lat.color.min() >= 0 and lat.color.max() < 24
  assert len(np.unique(lat.color)) == 24
  assert np.all(np.diff(lat.color) >= 0) and lat.color_start[-1] == lat.ntet
  for c in range(24):
    t = lat.tets[lat.color_start[c] : lat.color_start[c + 1]].ravel()
    assert len(t) == len(np.unique(t)), f"colour {c} has two tets sharing a node"
  counts = np.bincount(lat.tets.ravel(), minlength=lat.nnode)
  assert counts.min() >= 1, "a node without a tet"
  return counts


def test_box_lattice_colouring_and_geometry():
  l = 0.01
  half = np.array([0.05, 0.04, 0.03])
  lat = lattice.build(shapes.box(half), l)
  counts = _check_colouring(lat)
  interior = np.all(np.abs(lat.rest) < half - 1.01 * l, 1)
  assert interior.sum() > 50 and np.all(counts[interior] == 24)
  p = lat.rest[lat.tets]
  inner = np.all(np.abs(p) < half - 1e-9, (1, 2))  # tets with no node on the surface
  assert inner.sum() > lat.ntet / 3
  vol = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]) / 6
  np.testing.assert_allclose(np.abs(vol), lat.volumes, rtol=1e-9)
  np.testing.assert_allclose(lat.volumes[inner], l**3 / 12, rtol=1e-9)
  q = p[inner]
  np.testing.assert_allclose(np.linalg.norm(q[:, 1] - q[:, 0], axis=1), l)  # A-A edge
  np.testing.assert_allclose(np.linalg.norm(q[:, 3] - q[:, 2], axis=1), l)  # B-B edge
  for a, b in ((0, 2), (0, 3), (1, 2), (1, 3)):
    np.testing.assert_allclose(np.linalg.norm(q[:, b] - q[:, a], axis=1), np.sqrt(3) / 2 * l)
  # the rest matrices invert every tet's rest edges
  e = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]], -1)
  np.testing.assert_allclose(e @ lat.qinv, np.broadcast_to(np.eye(3), e.shape), atol=1e-9)


def _icosphere(r, levels):
  """An outward-wound triangle sphere of radius r (the icosahedron split `levels` times)."""
  t = (1 + 5**0.5) / 2
  v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
  v = [np.array(p, float) / np.linalg.norm(p) for p in v]
  f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
       [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
  for _ in range(levels):
    mids, nf = {}, []

    def mid(a, b):
      if (min(a, b), max(a, b)) not in mids:
        m = v[a] + v[b]
        v.append(m / np.linalg.norm(m))
        mids[(min(a, b), max(a, b))] = len(v) - 1
      return mids[(min(a, b), max(a, b))]

    for a, b, c in f:
      ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
      nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
    f = nf
  return np.array(v) * r, np.array(f)


CONFORMING = {
  # shape, spacing, volume tolerance: boxes exactly; curved faces lose the sagitta of the
  # triangles between their surface nodes, about (l / R)^2 / 4 of the volume
  "box-10x8x6cm-1cm": (lambda: shapes.box([0.05, 0.04, 0.03]), 0.01, 1e-9),
  "box-4.3x3.1x2.7cm-1cm": (lambda: shapes.box([0.0215, 0.0155, 0.0135]), 0.01, 1e-9),
  "box-4cm-5mm": (lambda: shapes.box([0.02, 0.02, 0.02]), 0.005, 1e-9),
  "sphere-r4cm-1cm": (lambda: shapes.sphere(0.04), 0.01, 0.02),
  "sphere-r3cm-5mm": (lambda: shapes.sphere(0.03), 0.005, 0.02),
  "mesh-icosphere-r4cm-1cm": (lambda: shapes.mesh(*_icosphere(0.04, 4), "cpu"), 0.01, 0.02),
  "mesh-box-5x3.3x2.1cm-5mm": (lambda: shapes.mesh(*_box_mesh([0.025, 0.0165, 0.0105]), "cpu"), 0.005, 1e-6),
}


def _box_mesh(half):
  corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * half
  quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
  return corners, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


@pytest.mark.parametrize("case", list(CONFORMING))
def test_lattice_conforms_to_its_shape(case):
  make, l, tol = CONFORMING[case]
  shape = make()
  lat = lattice.build(shape, l)
  _check_colouring(lat)
  # the tets fill the shape's volume, and the mass is density times that volume
  assert lat.tet_volume() == pytest.approx(shape.volume, rel=tol)
  assert lat.node_volumes().sum() == pytest.approx(shape.volume, rel=tol)
  # the boundary nodes lie on the surface (within 1% of the spacing), and the boundary is closed
  d = np.abs(shape.distance(lat.rest[lat.surface_nodes]))
  assert d.max() < 0.01 * l, f"a surface node {d.max() / l:.3f} spacings off the surface"
  assert np.all(shape.distance(lat.rest) < 0.01 * l)
  tri = lat.surface
  a, b, c = lat.rest[tri[:, 0]], lat.rest[tri[:, 1]], lat.rest[tri[:, 2]]
  assert np.einsum("ij,ij->", a, np.cross(b, c)) / 6 == pytest.approx(lat.tet_volume(), rel=1e-9)
  assert lat.volumes.min() > 0.1 * l**3 / 12  # no tet squashed flat at the surface


def test_sponge_mass_is_density_times_the_shape_volume():
  sim = mjsponge.load(SHAPED, device="cpu")
  for name, volume in (("ball", 4 / 3 * np.pi * 0.03**3), ("brick", 0.06 * 0.04 * 0.04)):
    view = sim.sponges[name]
    mass = sim.sponge_model.block_mass[0, list(sim.sponges).index(name)]
    assert mass == pytest.approx(view.block.config["density"] * volume, rel=0.035 if name == "ball" else 1e-6)


FREE = """
<mujoco>
  <extension><plugin plugin="mjsponge.sponge"/></extension>
  <option timestep="0.002" gravity="0 0 0"/>
  <worldbody>
    <body name="sponge" pos="0 0 0.5">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.03 0.02 0.02"/>
        <config key="spacing" value="0.01"/>
        <config key="iterations" value="{iterations}"/><config key="damping" value="{damping}"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def free_sponge():
  return mjsponge.load(FREE.format(iterations=8, damping=0), device="cpu")


def elastic_energy(sim, x):
  view = sim.sponges["sponge"]
  lat = view.block.lattice
  cfg = view.block.config
  mu, la = sponge.lame(cfg["young"], cfg["poisson"])
  p = x[lat.tets]
  P = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]], -1)
  F = P @ lat.qinv
  S = np.transpose(F, (0, 2, 1)) @ F
  v0 = lat.volumes
  e = 0.0
  for i in range(3):
    e += 0.5 * 2 * mu * (v0 * (np.sqrt(S[:, i, i]) - 1) ** 2).sum()
  for i, j in ((0, 1), (0, 2), (1, 2)):
    e += 0.5 * mu * (v0 * (S[:, i, j] / np.sqrt(S[:, i, i] * S[:, j, j])) ** 2).sum()
  jac = np.linalg.det(F)
  j0 = float(sponge_solver.J_BARRIER)
  c_vol = np.where(jac > j0, np.log(np.maximum(jac, j0)), np.log(j0) + (jac - j0) / j0)
  e += 0.5 * la * (v0 * c_vol**2).sum()
  return e


def node_masses(sim):
  return sim.sponge_model.nodes.mass.numpy()[0]


def stretched_spinning_start(sim):
  """Stretched along x, squeezed along y, drifting along x and spinning about z at 2 rad/s."""
  view = sim.sponges["sponge"]
  rest = view.rest_positions()[0]
  c = rest.mean(0)
  x = c + (rest - c) * np.array([1.06, 0.97, 1.0])
  v = np.zeros_like(x)
  v[:, 0] = 0.05
  v += np.cross([0.0, 0.0, 2.0], x - c)
  view.set_positions(x)
  view.set_velocities(v)
  return x, v


def momenta(m, x, v, about_centre=False):
  """Linear and angular momentum (about the world origin, or about the centre of mass)."""
  c = (m[:, None] * x).sum(0) / m.sum() if about_centre else np.zeros(3)
  return (m[:, None] * v).sum(0), (m[:, None] * np.cross(x - c, v)).sum(0)


def test_free_sponge_energy_and_momentum(free_sponge):
  sim = free_sponge
  sim.reset()
  view = sim.sponges["sponge"]
  m = node_masses(sim)
  x, v = stretched_spinning_start(sim)
  p0, L0 = momenta(m, x, v)
  _, L0c = momenta(m, x, v, about_centre=True)
  e_el0 = elastic_energy(sim, x)
  e0 = e_el0 + 0.5 * (m * (v**2).sum(1)).sum()
  energies = []
  for _ in range(20):
    sim.step(5)
    x, v = view.positions()[0], view.velocities()[0]
    energies.append(elastic_energy(sim, x) + 0.5 * (m * (v**2).sum(1)).sum())
  p1, L1 = momenta(m, x, v)
  assert max(energies) <= 1.01 * e0, f"energy grew from {e0:.3e} to {max(energies):.3e}"
  np.testing.assert_allclose(p1, p0, atol=1e-2 * np.linalg.norm(p0))
  np.testing.assert_allclose(L1, L0, atol=1e-2 * np.linalg.norm(L0))
  # the stretch relaxed: the shape is back at rest (elastic energy under 0.1% of the start's; it
  # falls to ~1e-7 of it within 0.02 s), and what is left moves rigidly: the energy of the drift
  # and of the spin that carries the kept angular momentum with the rest shape's inertia
  assert elastic_energy(sim, x) < 1e-3 * e_el0, f"elastic energy {elastic_energy(sim, x):.3e} J of {e_el0:.3e} J left"
  rest = view.rest_positions()[0]
  r = rest - (m[:, None] * rest).sum(0) / m.sum()
  inertia = (m * (r**2).sum(1)).sum() * np.eye(3) - (m[:, None, None] * r[:, :, None] * r[:, None, :]).sum(0)
  rigid = 0.5 * p0 @ p0 / m.sum() + 0.5 * L0c @ np.linalg.solve(inertia, L0c)
  assert energies[-1] == pytest.approx(rigid, rel=0.02), f"energy {energies[-1]:.4e} J, rigid motion {rigid:.4e} J"


def test_damping_keeps_the_spin_and_damps_the_deformation():
  """`damping` relaxes towards the rigid motion: both momenta stay, the wobble dies out."""
  sim = mjsponge.load(FREE.format(iterations=8, damping=50), device="cpu")
  view = sim.sponges["sponge"]
  m = node_masses(sim)
  x, v = stretched_spinning_start(sim)
  p0, L0 = momenta(m, x, v, about_centre=True)
  e0 = elastic_energy(sim, x)
  sim.step(100)  # 0.2 s: ten damping times
  x, v = view.positions()[0], view.velocities()[0]
  p1, L1 = momenta(m, x, v, about_centre=True)
  np.testing.assert_allclose(p1, p0, atol=1e-2 * np.linalg.norm(p0))
  # the spin alone (the undamped sponge keeps it within ~1% in float32 too)
  np.testing.assert_allclose(L1, L0, atol=2e-2 * np.linalg.norm(L0))

  def inertia(x):
    r = x - (m[:, None] * x).sum(0) / m.sum()
    return r, (m * (r**2).sum(1)).sum() * np.eye(3) - (m[:, None, None] * r[:, :, None] * r[:, None, :]).sum(0)

  r, i1 = inertia(x)
  omega = np.linalg.solve(i1, L1)
  wobble = v - p1 / m.sum() - np.cross(omega, r)
  # back at rest shape it spins as a rigid body with the same angular momentum (faster than
  # 2 rad/s: the stretched start had the larger moment of inertia)
  _, i_rest = inertia(view.rest_positions()[0])
  assert omega[2] == pytest.approx(L0[2] / i_rest[2, 2], rel=0.03), "the sponge lost its spin"
  assert np.abs(wobble).max() < 1e-3, f"deformation velocity {np.abs(wobble).max():.2e} m/s left after ten damping times"
  assert elastic_energy(sim, x) < 0.05 * e0


def test_patch_test_converges_to_affine(free_sponge):
  sim = free_sponge
  sim.reset()
  view = sim.sponges["sponge"]
  rest = view.rest_positions()[0]
  surf = view.block.lattice.surface_nodes
  A = np.array([[1.04, 0.02, 0.0], [0.0, 0.98, 0.01], [0.015, 0.0, 1.02]])
  c = rest.mean(0)
  affine = c + (rest - c) @ A.T
  rng = np.random.default_rng(0)
  x = affine.copy()
  interior = np.setdiff1d(np.arange(len(rest)), surf)
  x[interior] += rng.normal(scale=0.002, size=(len(interior), 3))
  # the boundary is held on the affine field: zero inverse mass in the solve
  model, state = sim.sponge_model, sim.sponge_state
  inv = state.inv_mass.numpy().copy()  # a copy: on the CPU .numpy() aliases the array
  held = inv.reshape(sim.nworld, -1).copy()
  held[:, surf] = 0.0
  state.inv_mass.assign(held.ravel())
  try:
    view.set_positions(x)
    view.set_velocities(0.0)
    err0 = np.abs(x[interior] - affine[interior]).max()
    for _ in range(200):
      sponge_solver.predict_positions(model, state, sim.colliders, sim.poses[1], 1e-3, sim.impulse)
      sponge_solver.solve(model, state, sim.colliders, sim.poses[1], 1e-3, sim.impulse)
      sponge_solver.finish(model, state, 1e-3, sim.health)
      view.set_velocities(0.0)
    x = view.positions()[0]
  finally:
    state.inv_mass.assign(inv)
  err = np.abs(x[interior] - affine[interior]).max()
  assert err < 0.02 * err0, f"interior error {err:.2e} m (started at {err0:.2e} m)"


def test_accessors_return_copies(free_sponge):
  # on the CPU device wp.array.numpy() aliases device memory: a user editing the result (or keeping
  # it as "the state at t0") must not touch the simulation
  view = free_sponge.sponges["sponge"]
  for get in (view.positions, view.velocities, view.saturation):
    a = get()
    before = a.copy()
    a += 1.0
    np.testing.assert_array_equal(get(), before, err_msg=get.__name__)


@pytest.fixture(scope="module")
def dropped():
  sim = mjsponge.load(os.path.join(ROOT, "models", "sponge_drop.xml"), nworld=2, device="cpu")
  view = sim.sponges["sponge"]
  q = view.velocities()
  q[1, :, 2] = -0.5  # world 1 is thrown down
  view.set_velocities(q)
  sim.step(250)
  return sim


@pytest.mark.slow
def test_sponge_comes_to_rest_on_the_table(dropped):
  view = dropped.sponges["sponge"]
  x, v = view.positions(), view.velocities()
  spacing = view.block.config["spacing"]
  table_top = 0.11
  assert np.linalg.norm(v, axis=2).max() < 1e-3
  assert (table_top - x[..., 2].min()) < 0.1 * spacing
  assert x[..., 2].min() > table_top - 0.1 * spacing


@pytest.mark.slow
def test_two_worlds_match_each_alone(dropped):
  alone = mjsponge.load(os.path.join(ROOT, "models", "sponge_drop.xml"), nworld=1, device="cpu")
  v = alone.sponges["sponge"].velocities()
  v[..., 2] = -0.5
  alone.sponges["sponge"].set_velocities(v)
  alone.step(250)
  np.testing.assert_allclose(alone.sponges["sponge"].positions()[0], dropped.sponges["sponge"].positions()[1], atol=1e-5)


PRESS = """
<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
  <option timestep="0.002" integrator="implicitfast"/>
  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.5 0.01" friction="1e-5 0 0"/>
    <body name="plate" pos="0 0 0.045">
      <joint name="press" type="slide" axis="0 0 1"/>
      <geom type="box" size="0.05 0.05 0.005" density="100" friction="1e-5 0 0"/>
    </body>
    <body name="sponge" pos="0 0 0.02">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.02 0.02 0.02"/><config key="spacing" value="0.01"/>
        <config key="young" value="3e4"/><config key="poisson" value="0.2"/>
        <config key="friction" value="0"/><config key="damping" value="20"/>
      </plugin>
    </body>
  </worldbody>
  <actuator><position name="press" joint="press" kp="1e5" kv="2000" ctrlrange="-0.1 0.1"/></actuator>
</mujoco>"""


def _set_ctrl(sim, value):
  c = sim.data.ctrl.numpy()
  c[:, 0] = value
  sim.data.ctrl.assign(c)


def _press_scene(spacing: float = 0.01, iterations: Optional[int] = None) -> str:
  """PRESS at another lattice spacing or iteration count."""
  xml = PRESS.replace('key="spacing" value="0.01"/>', f'key="spacing" value="{spacing}"/>', 1)
  if iterations is not None:
    xml = xml.replace('<config key="damping" value="20"/>', f'<config key="damping" value="20"/><config key="iterations" value="{iterations}"/>')
  return xml


def _press(sim, strain: float = 0.04):
  """Ramps the plate down to `strain` of the 4 cm cube and holds: (strain, E on the nominal
  16 cm^2, Poisson's ratio from the stretch of the inner nodes' affine fit)."""
  view = sim.sponges["sponge"]
  h0 = 0.04
  rest = view.rest_positions()[0]
  for k in range(6):
    _set_ctrl(sim, -min(1.0, (k + 1) / 3) * strain * h0)
    sim.step(30)
  eps = 1.0 - (h0 + sim.data.qpos.numpy()[0, 0]) / h0
  force = np.mean([sim.body_wrench()[0, 1, 2] for _ in range(10) if sim.step(5) is None])
  young = force / (2 * 0.02) ** 2 / eps
  cur = view.positions()[0]
  inner = np.all(np.abs(rest - rest.mean(0)) < 0.011, 1)
  X = np.c_[rest[inner] - rest[inner].mean(0), np.ones(inner.sum())]
  F = np.linalg.lstsq(X, cur[inner], rcond=None)[0][:3].T
  # the stretch of F = R U: the pressed block turns slowly about z (NOTES.md), which is no strain
  u, s, vt = np.linalg.svd(F)
  U = vt.T @ np.diag(s) @ vt
  nu = -0.5 * (U[0, 0] + U[1, 1] - 2.0) / (U[2, 2] - 1.0)
  return eps, young, nu


@pytest.mark.slow
def test_compression_recovers_young_and_poisson():
  """The default solver settings, 1 cm lattice, a dry scene: E from the nominal cross-section."""
  sim = mjsponge.load(PRESS, device="cpu")
  view = sim.sponges["sponge"]
  rest = view.rest_positions()[0]
  eps, young, nu = _press(sim)
  assert young == pytest.approx(3e4, rel=0.10), f"effective Young's modulus {young:.0f} Pa at strain {eps:.4f}"
  assert nu == pytest.approx(0.2, rel=0.20), f"effective Poisson ratio {nu:.3f}"
  # release: the block springs back to its rest bounding box, measured in its own frame (on these
  # frictionless plates nothing stops the slow spin about z the pressed lattice picks up, see NOTES)
  _set_ctrl(sim, 0.02)
  sim.step(300)
  cur = view.positions()[0]
  a, b = cur - cur.mean(0), rest - rest.mean(0)
  u, _, vt = np.linalg.svd(b.T @ a)
  np.testing.assert_allclose(np.ptp(a @ (u @ vt).T, 0), np.ptp(b, 0), rtol=0.02)


@pytest.mark.slow
def test_stiffness_does_not_depend_on_iterations():
  """4, 8 and 30 iterations: a few sweeps leave XPBD short of its converged stiffness unless the
  substep is short enough (`SpongeModel.dt_max`: fewer iterations run more substeps); it read
  25.7 / 29.4 / 31.0 kPa at one substep per stress-wave crossing."""
  young = {it: _press(mjsponge.load(_press_scene(iterations=it), device="cpu"))[1] for it in (4, 8, 30)}
  for it, e in young.items():
    assert e == pytest.approx(3e4, rel=0.10), young
  assert max(young.values()) < 1.10 * min(young.values()), young


@pytest.mark.slow
def test_stiffness_at_5mm():
  """The default settings at 5 mm: the lattice conforms and the solve converges at any spacing."""
  eps, young, nu = _press(mjsponge.load(_press_scene(0.005), device="cpu"))
  assert young == pytest.approx(3e4, rel=0.10), f"effective Young's modulus {young:.0f} Pa at strain {eps:.4f}"
  assert nu == pytest.approx(0.2, rel=0.20), f"effective Poisson ratio {nu:.3f}"


PUDDLE = """<body name="puddle" pos="0.2 0.2 0.006"><plugin plugin="mjsponge.fluid">
  <config key="size" value="0.02 0.02 0.005"/><config key="spacing" value="0.01"/>
  <config key="domain" value="-0.3 -0.3 -0.01 0.3 0.3 0.2"/></plugin></body>"""


def _wet(xml: str) -> str:
  """The scene with a puddle far from the sponge: the water sets the substep."""
  xml = xml.replace('<extension><plugin plugin="mjsponge.sponge"/>', '<extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/>')
  return xml.replace("  </worldbody>", PUDDLE + "\n  </worldbody>")


@pytest.mark.slow
def test_stiffness_in_a_wet_scene():
  """The water's substep (3 per 2 ms here) is too long for the sponge's stress wave: the sponge
  solves several times per substep (`Simulation.sponge_cycles`). On the water's substep alone it
  read 11.2 / 18.4 / 29.5 kPa at 4 / 8 / 30 iterations."""
  young = {}
  for it in (4, 8, 30):
    sim = mjsponge.load(_wet(_press_scene(iterations=it)), device="cpu")
    assert sim.water_model is not None and sim.sponge_cycles > 1
    young[it] = _press(sim)[1]
  for it, e in young.items():
    assert e == pytest.approx(3e4, rel=0.10), young
  assert max(young.values()) < 1.10 * min(young.values()), young


def test_solves_key_fixes_the_solves_per_water_substep():
  auto = mjsponge.load(_wet(_press_scene(iterations=4)), device="cpu")
  assert auto.sponge_cycles == 5 and auto.sponge_dt == pytest.approx(auto.substep_dt / 5)
  fixed = _press_scene(iterations=4).replace('<config key="iterations" value="4"/>', '<config key="iterations" value="4"/><config key="solves" value="2"/>')
  assert mjsponge.load(_wet(fixed), device="cpu").sponge_cycles == 2
  # without water the substep is the sponge's own: the key would do nothing
  with pytest.raises(mjsponge.ConfigError, match="'sponge', key 'solves'"):
    mjsponge.load(fixed, device="cpu")


FALLING_WET = """<mujoco><extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <body name="sponge" pos="0 0 0.3"><plugin plugin="mjsponge.sponge">
      <config key="size" value="0.02 0.02 0.02"/><config key="spacing" value="0.01"/><config key="saturation" value="1"/>
      <config key="solves" value="4"/></plugin></body>
    <body name="drop" pos="0.15 0 0.3"><plugin plugin="mjsponge.fluid">
      <config key="size" value="0.01 0.01 0.01"/><config key="spacing" value="0.01"/>
      <config key="domain" value="-0.2 -0.2 -0.2 0.3 0.2 0.5"/></plugin></body>
  </worldbody></mujoco>"""


def test_a_full_sponge_falls_freely_with_several_solves_per_substep():
  """Nodes, the pore water they drag and a far drop all fall at g with 4 solves per substep. With
  the drag exchanged once per substep at the node's mean velocity it fell 10% slow."""
  sim = mjsponge.load(FALLING_WET, device="cpu")
  assert sim.sponge_cycles == 4
  sim.step(20)
  vz = -9.81 * sim.time
  assert sim.sponges["sponge"].velocities()[0, :, 2].mean() == pytest.approx(vz, rel=0.005)
  for name, f in sim.fluids.items():
    assert f.velocities()[0, :, 2].mean() == pytest.approx(vz, rel=0.005), name


def _hang_far_away(dx: float, dy: float) -> str:
  """sponge_hang.xml with everything moved by (dx, dy, 0) in a frame."""
  with open(os.path.join(ROOT, "models", "sponge_hang.xml")) as f:
    xml = f.read()
  xml = xml.replace('size="0.5 0.5 0.01"', 'size="5 5 0.01"')
  return xml.replace("<worldbody>", f'<worldbody><frame pos="{dx} {dy} 0">', 1).replace("</worldbody>", "</frame></worldbody>", 1)


@pytest.fixture(scope="module")
def hanging():
  """sponge_hang at the origin and 3 m away along x and y, after 0.5 s: (load, weight, mean sag)."""
  out = {}
  for where, (dx, dy) in {"origin": (0.0, 0.0), "3 m away": (3.0, 3.0)}.items():
    sim = mjsponge.load(_hang_far_away(dx, dy), device="cpu")
    view = sim.sponges["sponge"]
    sim.step(250)
    loads = []
    for _ in range(5):
      sim.step(10)
      loads.append(sim.data.actuator_force.numpy()[0, 0] - sim.mj_model.body_mass[1] * 9.81)
    sag = float(np.mean(view.rest_positions()[..., 2] - view.positions()[0, :, 2]))
    out[where] = (float(np.mean(loads)), float(view.mass()[0] * 9.81), sag, sim)
  return out


@pytest.mark.slow
def test_holder_carries_the_sponge(hanging):
  load, weight, _, sim = hanging["origin"]
  # weighed against the sponge's own weight (6 g under a 65 g holder), not the total. It read
  # 0.968 of it while the solve kept positions, not displacements: the last place of a float32
  # position ate the small corrections
  assert load == pytest.approx(weight, rel=0.01), f"the holder carries {load:.4f} N of the sponge's {weight:.4f} N"
  view = sim.sponges["sponge"]
  assert abs(sim.body_wrench()[0, 1, 0]) < 0.01 * weight
  pinned = sim.sponge_model.pinned
  v = view.velocities()
  v[0, ~pinned, 0] += 0.3  # a sideways push on the free part of the sponge
  view.set_velocities(v)
  sim.step(1)  # the first step after the push (the sponge then rings about the holder)
  assert sim.body_wrench()[0, 1, 0] > 0.2 * weight, "the holder does not feel the push"


@pytest.mark.slow
def test_a_sponge_far_from_the_origin_feels_the_same_forces(hanging):
  # float32 positions 3 m out have a last place of 0.24 um, 8x that at the origin; the solve moves
  # displacements and carries the bits a position drops, so nothing depends on where the scene is
  # (before: the holder read 0.968 of the weight at the origin and 0.989 at 3 m)
  l0, w, sag0, _ = hanging["origin"]
  l3, _, sag3, _ = hanging["3 m away"]
  assert l3 == pytest.approx(l0, rel=0.01) and l3 == pytest.approx(w, rel=0.01), (l0 / w, l3 / w)
  assert sag3 == pytest.approx(sag0, rel=0.01), f"sag {sag0 * 1e3:.4f} mm at the origin, {sag3 * 1e3:.4f} mm 3 m away"


LIGHT_HOLDER = """
<mujoco model="light_holder">
  <extension><plugin plugin="mjsponge.sponge"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <body name="holder" pos="0 0 0.1">
      <joint name="lift" type="slide" axis="0 0 1" damping="5"/>
      <geom name="holder" type="box" size="0.035 0.035 0.006" mass="0.005"/>
    </body>
    <body name="sponge" pos="0 0 0.07">
      <plugin plugin="mjsponge.sponge">
        <config key="size" value="0.03 0.03 0.03"/><config key="spacing" value="0.01"/>
        <config key="density" value="60"/><config key="pin" value="holder"/><config key="damping" value="5"/>
      </plugin>
    </body>
  </worldbody>
  <actuator><position name="lift" joint="lift" kp="2000"/></actuator>
</mujoco>"""


@pytest.mark.slow
def test_light_holder_carries_a_sponge_twice_its_mass():
  # a 5 g holder on a servo-held slide and an 11 g sponge pinned under it, at a 2 ms step: with
  # the holder's impulses handed over once per step it rang at +-7.5 N and threw nodes at 14 m/s
  sim = mjsponge.load(LIGHT_HOLDER, device="cpu")
  view = sim.sponges["sponge"]
  holder = sim.mj_model.body("holder")
  assert view.mass()[0] > 2 * holder.mass[0]
  sim.step(200)  # 0.4 s to settle
  force, speed, node_speed = [], [], []
  for _ in range(50):
    sim.step(1)
    force.append(sim.data.actuator_force.numpy()[0, 0])
    speed.append(sim.data.qvel.numpy()[0, 0])
    node_speed.append(np.abs(view.velocities()[0]).max())
  weight = view.mass()[0] * 9.81
  load = np.array(force) - holder.mass[0] * 9.81
  assert load.mean() == pytest.approx(weight, rel=0.02), f"the holder carries {load.mean():.4f} N of {weight:.4f} N"
  assert load.std() < 0.01 * weight, f"the load swings by {load.std():.5f} N"
  assert np.sqrt(np.mean(np.square(speed))) < 1e-3, "the holder is not at rest"
  assert max(node_speed) < 1e-3, f"sponge nodes still move at {max(node_speed):.4f} m/s"


@pytest.mark.slow
def test_plate_reaction_grows_with_compression():
  sim = mjsponge.load(os.path.join(ROOT, "models", "squish_planes.xml"), device="cpu")
  c = sim.data.ctrl.numpy()
  c[0] = [0.02, -0.02]
  sim.data.ctrl.assign(c)
  sim.step(65)  # the plates close the 5 mm gap to the sponge
  means = []
  for _ in range(4):  # four windows of 0.08 s, each closing the gap by 8 % of the sponge's height
    f = []
    for _ in range(8):
      sim.step(5)
      f.append(sim.body_wrench()[0, 2, 2])
    means.append(np.mean(f))
  assert means[0] > 0 and np.all(np.diff(means) > 0), f"top plate force per window {np.round(means, 2)} N"


SHAPED = """
<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
  <asset>
    <mesh name="wedge" vertex="-0.03 -0.02 -0.02  0.03 -0.02 -0.02  0.03 0.02 -0.02  -0.03 0.02 -0.02
                               -0.03 -0.02 0.02  0.03 -0.02 0.02  0.03 0.02 0.02  -0.03 0.02 0.02"/>
  </asset>
  <worldbody>
    <geom name="ball_shape" type="sphere" size="0.03" contype="0" conaffinity="0" pos="1 1 1"/>
    <body name="ball" pos="0 0 0.2">
      <plugin plugin="mjsponge.sponge">
        <config key="shape" value="ball_shape"/><config key="spacing" value="0.01"/>
      </plugin>
    </body>
    <body name="brick" pos="0.2 0 0.2">
      <plugin plugin="mjsponge.sponge">
        <config key="shape" value="wedge"/><config key="spacing" value="0.01"/>
      </plugin>
    </body>
  </worldbody>
</mujoco>"""


def test_sponge_shapes_from_a_geom_and_a_mesh():
  sim = mjsponge.load(SHAPED, device="cpu")
  ball = sim.sponges["ball"]
  x = ball.rest_positions()[0] - np.array([0.0, 0.0, 0.2])
  centroids = x[ball.tets()].mean(1)
  assert np.all(np.linalg.norm(centroids, axis=1) <= 0.03 + 1e-9)
  assert ball.volume()[0] == pytest.approx(4 / 3 * np.pi * 0.03**3, rel=0.035)  # (l / R)^2 / 4 short
  brick = sim.sponges["brick"]
  xb = brick.rest_positions()[0] - np.array([0.2, 0.0, 0.2])
  assert np.all(np.abs(xb[brick.tets()].mean(1)) <= np.array([0.03, 0.02, 0.02]) + 1e-9)
  assert sim.colliders.ncollider == 0  # the shape geom itself is no obstacle


def test_pin_without_nodes_inside_is_an_error(tmp_path):
  xml = FREE.format(iterations=2, damping=0).replace(
    '<config key="iterations" value="2"/>', '<config key="iterations" value="2"/><config key="pin" value="far"/>'
  ).replace("<worldbody>", '<worldbody><body name="far" pos="1 1 1"><geom size="0.01"/></body>')
  path = tmp_path / "pin.xml"
  path.write_text(xml)
  with pytest.raises(mjsponge.ConfigError, match=r"pin.xml: body 'sponge', key 'pin': no sponge node lies inside"):
    mjsponge.load(str(path), device="cpu")


def test_fused_solve_matches_the_colour_launches():
  # the one-launch solve (a block per world, barriers between colours) does the colour launches'
  # arithmetic in their order; on the CPU (one thread per block) bit for bit
  path = os.path.join(ROOT, "models", "sponge_hang.xml")
  launches, fused = (mjsponge.load(path, nworld=2, device="cpu") for _ in range(2))
  fused.sponge_model.fused_solve = True
  launches.sponge_model.fused_solve = False
  for sim in (launches, fused):
    sim.sponges["sponge"].set_velocities(np.array([0.2, 0.0, -0.1]))  # swinging: contacts and pins at work
    sim.step(30)
  a, b = launches.sponges["sponge"], fused.sponges["sponge"]
  assert np.abs(a.positions() - a.rest_positions()).max() > 1e-4  # it did move (0.36 mm)
  np.testing.assert_array_equal(a.positions(), b.positions())
  np.testing.assert_array_equal(launches.body_wrench(), fused.body_wrench())


def test_fused_solve_matches_the_colour_launches_with_sponges_in_contact():
  # the surfaces' pushes (`selfcontact`) run inside the fused launch and as two launches per
  # iteration on the colour path: the same pushes, bit for bit on the CPU
  from test_selfcontact import STACK

  launches, fused = (mjsponge.load(STACK, nworld=2, device="cpu") for _ in range(2))
  fused.sponge_model.fused_solve = True
  launches.sponge_model.fused_solve = False
  for sim in (launches, fused):
    sim.step(100)
  gap = launches.sponges["top"].positions()[0][:, 2].min() - launches.sponges["bottom"].positions()[0][:, 2].max()
  assert 0.0 < gap < 0.004, gap  # come down from 4.9 mm onto the spheres (without them it falls in)
  for name in ("top", "bottom"):
    np.testing.assert_array_equal(launches.sponges[name].positions(), fused.sponges[name].positions())


def test_shared_solve_matches_the_fused_solve():
  """`solve_shared` (the fused solve on one world's copies of its nodes, in shared memory on CUDA,
  a static buffer here) indexes, copies in and copies out as the fused solve reads the arrays: bit
  for bit on the CPU, with pins, the floor and the two sponges' pushes at work."""
  from test_selfcontact import STACK

  for scene in (os.path.join(ROOT, "models", "sponge_hang.xml"), STACK):
    shared, fused = (mjsponge.load(scene, nworld=2, device="cpu") for _ in range(2))
    for sim, flag in ((shared, True), (fused, False)):
      sim.sponge_model.fused_solve = True
      sim.sponge_model.shared_solve = flag
      for view in sim.sponges.values():
        view.set_velocities(np.array([0.2, 0.0, -0.1]))
      sim.step(30)
    for name, view in fused.sponges.items():
      assert np.abs(view.positions() - view.rest_positions()).max() > 1e-4
      np.testing.assert_array_equal(shared.sponges[name].positions(), view.positions())
    np.testing.assert_array_equal(shared.body_wrench(), fused.body_wrench())


BAD_START = """
<mujoco><extension><plugin plugin="mjsponge.sponge"/><plugin plugin="mjsponge.fluid"/></extension>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.01"/>
    <geom name="crate" type="box" pos="0 0 0.1" size="0.05 0.05 0.05"/>
    {bodies}
  </worldbody>
</mujoco>"""


@pytest.mark.parametrize("bodies, words", [
  # a sponge placed inside a solid box (it used to load and blow up: 64 -> 483 cm^3 in 20 steps)
  ('<body name="boxed" pos="0 0 0.1"><plugin plugin="mjsponge.sponge"><config key="size" value="0.02 0.02 0.02"/>'
   '<config key="spacing" value="0.01"/></plugin></body>', ("'boxed'", "'crate'", "inside")),
  # a sponge too large for any memory
  ('<body name="huge" pos="0 0 0.5"><plugin plugin="mjsponge.sponge"><config key="size" value="1 1 1"/>'
   '<config key="spacing" value="0.005"/></plugin></body>', ("'huge'", "'spacing'", "lattice nodes")),
  # water that would mostly start inside the crate
  ('<body name="flooded" pos="0 0 0.1"><plugin plugin="mjsponge.fluid"><config key="size" value="0.04 0.04 0.04"/>'
   '<config key="spacing" value="0.01"/></plugin></body>', ("'flooded'", "'crate'")),
])
def test_bad_starts_are_config_errors(bodies, words):
  with pytest.raises(mjsponge.ConfigError) as err:
    mjsponge.load(BAD_START.format(bodies=bodies), device="cpu")
  for w in words:
    assert w in str(err.value), str(err.value)


def test_a_sponge_blown_apart_is_reported(free_sponge):
  sim = free_sponge
  sim.reset()
  view = sim.sponges["sponge"]
  sim.check()  # at rest: no alarm
  rest = view.rest_positions()
  c = rest.mean(1, keepdims=True)
  view.set_positions(c + 1.6 * (rest - c))  # 4.1 times its volume, as a blow-up leaves it
  with pytest.raises(mjsponge.SimulationDiverged, match="blown apart"):
    sim.check()
  sim.reset()


def test_geoms_gathered_near_each_node_give_the_contacts_of_every_geom(monkeypatch):
  """models/squish_planes.xml, the plates closing on the sponge for 60 steps: with each solve's
  near geoms (`sponge.model.NearGeoms`) and with every node testing every geom (no room for any,
  and every geom counted near), the positions and the plates' loads agree bit for bit; the floor
  (a plane) is left out of the nodes that are far above it."""
  import warp as wp

  from mjsponge.sponge import solver

  path = os.path.join(ROOT, "models", "squish_planes.xml")
  sims = [mjsponge.load(path, device="cpu") for _ in range(2)]
  near = sims[1].sponge_state.near
  near.geom = wp.zeros((near.count.shape[0], 0), dtype=int, device="cpu")
  for s in sims:
    c = s.data.ctrl.numpy()
    c[0] = [0.02, -0.02]
    s.data.ctrl.assign(c)
  reach = solver.NEAR_REACH
  for _ in range(60):
    sims[0].step(1)
    monkeypatch.setattr(solver, "NEAR_REACH", 1e6)
    sims[1].step(1)
    monkeypatch.setattr(solver, "NEAR_REACH", reach)
  kept, every = (s.sponge_state.near.count.numpy() for s in sims)
  assert (every == -1).all()
  print("nodes by geoms near them:", np.bincount(kept))
  assert kept.max() >= 1 and kept.max() < 3, np.bincount(kept)  # a plate or two, never the floor
  np.testing.assert_array_equal(sims[0].sponge_state.x.numpy(), sims[1].sponge_state.x.numpy())
  load = [s.colliders.colliders.impulse.numpy() for s in sims]  # the last step's, per geom
  assert np.abs(load[0]).max() > 0
  np.testing.assert_array_equal(load[0], load[1])
  np.testing.assert_array_equal(sims[0].data.qvel.numpy(), sims[1].data.qvel.numpy())


SHAPES_ON_A_SPONGE = """<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
<option timestep="0.002"/>
<asset><mesh name="octahedron" vertex="0 0 .012  .012 0 0  0 .012 0  -.012 0 0  0 -.012 0  0 0 -.012"/></asset>
<worldbody><geom name="floor" type="plane" size="1 1 0.1"/>
<body name="sponge" pos="0 0 0.0101"><plugin plugin="mjsponge.sponge"><config key="size" value="0.05 0.05 0.01"/>
  <config key="spacing" value="0.01"/><config key="damping" value="5"/></plugin></body>
<body pos="-0.025 -0.025 0.045"><freejoint/><geom type="sphere" size="0.012" density="300"/></body>
<body pos="0.025 -0.025 0.045" euler="0 90 0"><freejoint/><geom type="capsule" size="0.008 0.012" density="300"/></body>
<body pos="-0.025 0.025 0.045"><freejoint/><geom type="ellipsoid" size="0.014 0.01 0.008" density="300"/></body>
<body pos="0.025 0.025 0.045" euler="30 0 0"><freejoint/><geom type="cylinder" size="0.01 0.008" density="300"/></body>
<body pos="0 0 0.05"><freejoint/><geom type="mesh" mesh="octahedron" density="300"/></body>
</worldbody></mujoco>"""


def test_near_geoms_of_every_type_thrown_onto_a_sponge_give_the_contacts_of_every_geom(monkeypatch):
  """A sphere, a capsule, an ellipsoid, a cylinder and a mesh thrown down at 1.5 m/s (spinning)
  onto a sponge, 30 steps: with each solve's near geoms and with every node testing every geom,
  the nodes and the bodies agree bit for bit; each shape pressed on the sponge, and was near some
  nodes' predicted positions and left out of others' tests."""
  import warp as wp

  from mjsponge.sponge import solver

  sims = [mjsponge.load(SHAPES_ON_A_SPONGE, device="cpu") for _ in range(2)]
  near = sims[1].sponge_state.near
  near.geom = wp.zeros((near.count.shape[0], 0), dtype=int, device="cpu")
  for s in sims:
    qv = s.data.qvel.numpy()
    for b in range(5):
      qv[0, 6 * b : 6 * b + 6] = [0.0, 0.0, -1.5, 3.0, -2.0, 5.0]
    s.data.qvel.assign(qv)
  reach = solver.NEAR_REACH
  ncol = sims[0].colliders.ncollider
  seen, pressed = np.zeros(ncol, int), np.zeros(ncol, bool)
  nstep = 30
  for _ in range(nstep):
    sims[0].step(1)
    monkeypatch.setattr(solver, "NEAR_REACH", 1e6)
    sims[1].step(1)
    monkeypatch.setattr(solver, "NEAR_REACH", reach)
    count, geom = sims[0].sponge_state.near.count.numpy(), sims[0].sponge_state.near.geom.numpy()
    for k in np.flatnonzero(count > 0):
      seen[geom[k, : count[k]]] += 1
    pressed |= np.abs(sims[0].colliders.colliders.impulse.numpy()[0, :, :3]).sum(axis=1) > 0
  np.testing.assert_array_equal(sims[0].sponge_state.x.numpy(), sims[1].sponge_state.x.numpy())
  np.testing.assert_array_equal(sims[0].data.qpos.numpy(), sims[1].data.qpos.numpy())
  print("node-solves with each geom near (last solve of each step):", seen, "pressed:", pressed)
  assert pressed[1:].all(), pressed  # every thrown shape pressed on the sponge
  assert (seen[1:] < nstep * sims[0].sponge_model.nnode).all(), seen  # and was left out of some nodes' tests
