"""Sponges against each other and against themselves (docs/physics.md, "Sponge against sponge")."""

import re
from pathlib import Path

import numpy as np
import pytest

import mjsponge
from mjsponge import geometry
from mjsponge.sponge import selfcontact

MODELS = Path(__file__).resolve().parent.parent / "models"

STACK = """<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
<option timestep="0.002"/>
<worldbody><geom name="floor" type="plane" size="1 1 0.1"/>
<body name="bottom" pos="0 0 0.0101"><plugin plugin="mjsponge.sponge"><config key="size" value="0.03 0.03 0.01"/>
  <config key="spacing" value="0.01"/><config key="damping" value="5"/></plugin></body>
<body name="top" pos="0.005 0.003 0.035"><plugin plugin="mjsponge.sponge"><config key="size" value="0.02 0.02 0.01"/>
  <config key="spacing" value="0.01"/><config key="damping" value="5"/></plugin></body>
</worldbody></mujoco>"""


def _voxel_surface(filled, pitch, origin):
  """The outward triangle surface of a grid of filled voxels: (vertices (n, 3), faces (m, 3))."""
  verts, index, faces = [], {}, []

  def vid(p):
    p = tuple(int(c) for c in p)
    if p not in index:
      index[p] = len(verts)
      verts.append(p)
    return index[p]

  for cell in zip(*np.nonzero(filled)):
    for ax in range(3):
      for side in (0, 1):
        nb = list(cell)
        nb[ax] += 1 if side else -1
        if all(0 <= nb[a] < filled.shape[a] for a in range(3)) and filled[tuple(nb)]:
          continue
        u, v = [a for a in range(3) if a != ax]
        corner = np.array(cell)
        corner[ax] += side
        quad = []
        for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
          p = corner.copy()
          p[u] += du
          p[v] += dv
          quad.append(vid(p))
        # counter-clockwise in (u, v) faces +ax when (u, v, ax) is a right-handed triple
        outward = ((u, v, ax) in ((0, 1, 2), (1, 2, 0), (2, 0, 1))) == bool(side)
        tris = [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
        faces += tris if outward else [(a, c, b) for a, b, c in tris]
  return np.array(verts, float) * pitch + origin, np.array(faces)


def _u_scene():
  """A U of foam (8 x 4 x 6 cm, arms 3 cm wide either side of a 2 cm slot, 1 cm lattice) between
  two kinematic plates, without gravity."""
  filled = np.ones((8, 4, 6), bool)
  filled[3:5, :, 2:] = False
  v, f = _voxel_surface(filled, 0.01, np.array([-0.04, -0.02, 0.0]))
  vs = " ".join(f"{c:.4f}" for c in v.ravel())
  fs = " ".join(str(i) for i in f.ravel())
  return f"""<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
<option timestep="0.002" gravity="0 0 0"/>
<asset><mesh name="u" vertex="{vs}" face="{fs}"/></asset>
<worldbody>
<body name="left" mocap="true" pos="-0.052 0 0.04"><geom type="box" size="0.01 0.03 0.02"/></body>
<body name="right" mocap="true" pos="0.052 0 0.04"><geom type="box" size="0.01 0.03 0.02"/></body>
<body name="u"><plugin plugin="mjsponge.sponge"><config key="shape" value="u"/><config key="spacing" value="0.01"/>
  <config key="damping" value="10"/><config key="friction" value="0.5"/></plugin></body>
</worldbody></mujoco>"""


def _outward_normals(x, tri):
  n = np.zeros_like(x)
  fn = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
  for j in range(3):
    np.add.at(n, tri[:, j], fn)
  return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def surface_nodes_inside(lat, x):
  """Surface nodes that lie inside the sponge's own deformed surface (winding number), each
  tested a twentieth of a spacing out along its outward normal so that it does not sit on it."""
  sn = lat.surface_nodes
  q = x[sn] + _outward_normals(x, lat.surface)[sn] * 0.05 * lat.spacing
  return int(geometry.points_inside(x, lat.surface, q, "cpu").sum())


def inverted_tets(lat, x):
  def det(p):
    e = np.stack([p[:, i] - p[:, 0] for i in (1, 2, 3)], -1)
    return np.linalg.det(e)

  return int((np.sign(det(x[lat.tets])) != np.sign(det(lat.rest[lat.tets]))).sum())


def test_stacked_sponges_rest_on_each_other():
  sim = mjsponge.load(STACK, device="cpu")
  bottom, top = sim.sponges["bottom"], sim.sponges["top"]
  h = bottom.block.lattice.spacing
  sim.step(200)  # 0.4 s: dropped 5 mm, settled
  b, t = bottom.positions()[0], top.positions()[0]
  inside = geometry.points_inside(b, bottom.block.lattice.surface, t, "cpu")
  assert inside.sum() == 0, f"{inside.sum()} of the top sponge's nodes inside the bottom one"
  gap = t[:, 2].min() - b[:, 2].max()
  # the two surfaces rest a contact shell apart: at most the two spheres' diameter
  assert 0.0 < gap <= 2 * selfcontact.RADIUS * h * 1.05, f"gap {gap * 1e3} mm"
  v = top.velocities()[0]
  assert np.sqrt(np.mean(np.sum(v ** 2, axis=1))) < 1e-3


def test_u_squeezed_shut_does_not_pass_through_itself():
  """The plates move in at 5 cm/s, 1.5 cm each (they start 2 mm from the U): the slot (2 cm)
  closes and the arms are pressed against each other for the rest (without the spheres they
  pass through each other by 0.8 cm of travel)."""
  sim = mjsponge.load(_u_scene(), device="cpu")
  sponge = sim.sponges["u"]
  lat = sponge.block.lattice
  h = lat.spacing
  left = (lat.rest[:, 0] < -0.005) & (lat.rest[:, 2] > 0.025)
  right = (lat.rest[:, 0] > 0.005) & (lat.rest[:, 2] > 0.025)
  mp0 = sim.data.mocap_pos.numpy().copy()
  closest = np.inf
  while sim.time < 0.3 - 1e-9:
    travel = min(0.015, 0.05 * (sim.time + sim.timestep))
    mp = mp0.copy()
    mp[0, 0, 0] += travel
    mp[0, 1, 0] -= travel
    sim.data.mocap_pos.assign(mp)
    sim.step(1)
    x = sponge.positions()[0]
    if int(round(sim.time / sim.timestep)) % 10 == 0:
      assert surface_nodes_inside(lat, x) == 0, f"at {travel * 100:.2f} cm of travel"
      assert inverted_tets(lat, x) == 0, f"at {travel * 100:.2f} cm of travel"
    d = np.linalg.norm(x[left][:, None] - x[right][None], axis=2).min()
    closest = min(closest, d)
  x = sponge.positions()[0]
  # the arms came into contact (the slot closed to the shell) and were kept a shell apart
  assert 2 * selfcontact.RADIUS * h * 0.9 <= closest <= 2 * selfcontact.RADIUS * h * 1.1, f"closest approach {closest * 1e3} mm"


def test_a_sponge_wrung_half_a_turn_keeps_its_tets_and_its_surface():
  """models/wring.xml, dry: the grips turn 90 degrees each way (180 between them). No tet turns
  inside out and no surface node ends inside the sponge's own surface. (At half a turn this
  sponge's surfaces stay a shell apart, so the spheres do not act here; a wrung sponge whose
  tets invert or whose surface folds through itself fails.)"""
  xml = (MODELS / "wring.xml").read_text()
  xml = re.sub(r'<body name="water".*?</body>', "", xml, flags=re.S)
  xml = xml.replace('<plugin plugin="mjsponge.fluid"/>', "").replace('<config key="saturation" value="1"/>', "")
  sim = mjsponge.load(xml, device="cpu")
  sponge = sim.sponges["sponge"]
  lat = sponge.block.lattice
  c = sim.data.ctrl.numpy()
  c[0] = [np.pi / 2, -np.pi / 2]
  sim.data.ctrl.assign(c)
  for _ in range(5):  # 0.5 s, checked every 0.1 s
    sim.step(50)
    x = sponge.positions()[0]
    assert inverted_tets(lat, x) == 0, f"at {sim.time:.2f} s"
    assert surface_nodes_inside(lat, x) == 0, f"at {sim.time:.2f} s"
  q = sim.data.qpos.numpy()[0]
  assert np.degrees(q[0] - q[1]) >= 170.0, np.degrees(q[0] - q[1])


def test_worlds_do_not_touch_each_other():
  """Two worlds of the stacked scene. In the second, the lower sponge is moved 10 cm aside and
  the upper one 1.5 cm down, into the place of the first world's lower sponge: it falls freely
  (every node moved alike) and the first world steps as it does alone."""
  one = mjsponge.load(STACK, device="cpu")
  two = mjsponge.load(STACK, nworld=2, device="cpu")
  ss = two.sponge_state
  x = ss.x.numpy().reshape(2, -1, 3)
  bottom, top = (two.sponges[n].block for n in ("bottom", "top"))
  x[1, bottom.start : bottom.stop, 0] += 0.1
  x[1, top.start : top.stop, 2] -= 0.015
  ss.x.assign(x.reshape(-1, 3))
  top0 = x[1, top.start : top.stop].copy()
  one.step(10)
  two.step(10)
  np.testing.assert_array_equal(two.sponges["top"].positions()[0], one.sponges["top"].positions()[0])
  np.testing.assert_array_equal(two.sponges["bottom"].positions()[0], one.sponges["bottom"].positions()[0])
  moved = two.sponges["top"].positions()[1] - top0
  assert moved[:, 2].mean() < -1e-4  # it fell
  assert np.abs(moved - moved.mean(0)).max() < 1e-6, np.abs(moved - moved.mean(0)).max()


PRESS = """<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
<option timestep="0.002"/>
<worldbody><geom name="floor" type="plane" size="1 1 0.1"/>
<body name="plate" mocap="true" pos="0 0 0.05"><geom type="box" size="0.05 0.05 0.005"/></body>
<body name="cube" pos="0 0 0.0201"><plugin plugin="mjsponge.sponge"><config key="size" value="0.02 0.02 0.02"/>
  <config key="spacing" value="0.01"/><config key="damping" value="5"/><config key="friction" value="1"/></plugin></body>
</worldbody></mujoco>"""


def _pressed(steps):
  """The 4 cm cube under the plate (5 mm above it), pressed 40% (1.6 cm) at 8 cm/s and held: (nnode, 3)
  at the end."""
  sim = mjsponge.load(PRESS, device="cpu")
  mp0 = sim.data.mocap_pos.numpy().copy()
  for k in range(steps):
    mp = mp0.copy()
    mp[0, 0, 2] -= min(0.0049 + 0.016, 0.08 * (k + 1) * sim.timestep)
    sim.data.mocap_pos.assign(mp)
    sim.step(1)
  return sim.sponges["cube"].positions()[0]


def test_a_pressed_sponge_does_not_push_its_own_surface(monkeypatch):
  """A cube pressed to 60% of its height, its sides bulging, steps bit for bit as with no spheres
  at all: the pairs of one sponge that are neighbours at rest (under `REST_APART`) never touch,
  and those farther apart at rest stay out of reach at this strain. (Measured: with the skip at 1.0
  spacings instead of 2, the cube's nodes end up to 0.47 mm from where they would be without
  spheres; at 1.2, bit for bit.)"""
  steps = 200  # 0.4 s: 0.26 s of pressing, then held
  x = _pressed(steps)
  assert np.ptp(x[:, 2]) < 0.025, f"pressed to {np.ptp(x[:, 2]) * 100:.2f} cm"  # 4 cm less 1.6
  monkeypatch.setattr(selfcontact, "RADIUS", 1e-9)
  np.testing.assert_array_equal(x, _pressed(steps))


BAR = """<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
<option timestep="0.002"/>
<worldbody><geom name="floor" type="plane" size="1 1 0.1"/>
<body name="bar" mocap="true" pos="0 0 0.03"><geom type="box" size="0.004 0.03 0.01"/></body>
<body name="slab" pos="0 0 0.0101"><plugin plugin="mjsponge.sponge"><config key="size" value="0.02 0.02 0.01"/>
  <config key="spacing" value="0.005"/><config key="damping" value="5"/></plugin></body>
</worldbody></mujoco>"""


@pytest.mark.slow
def test_a_bar_pressed_deep_into_a_slab_holds_steady():
  """An 8 mm bar, longer than the slab is wide, pressed 11.4 mm (57%) into a 4 x 4 x 2 cm slab
  (5 mm lattice) over 0.3 s and held. Under the bar's ends the slab's side faces fold, bringing
  surface nodes 1.6 spacings apart at rest within the spheres' reach: with `REST_APART` at 1.5
  spacings they pushed against the crushed tets there and the slab blew apart at 0.3 s
  (SimulationDiverged); at 2 it holds (measured: the same 32 inverted tets and 11.86 N as
  without spheres). (It ends with 32 of
  its 3,584 tets inverted under the bar's edges, whose nodes do not come to rest:
  docs/physics.md, "tets inverted at the edge of a pad".)"""
  sim = mjsponge.load(BAR, device="cpu")
  mp0 = sim.data.mocap_pos.numpy().copy()
  load = []
  for k in range(190):  # 0.3 s of pressing, 0.08 s held
    mp = mp0.copy()
    mp[0, 0, 2] -= min(0.0114, 0.0114 * (k + 1) * sim.timestep / 0.3)
    sim.data.mocap_pos.assign(mp)
    sim.step(1)
    if k >= 165:
      load.append(sim.body_wrench()[0, 1, 2])
  speed = np.linalg.norm(sim.sponges["slab"].velocities()[0], axis=1)
  load = np.asarray(load)
  # the bar holds a steady load (measured 11.86 N, steady to 2 mN over the last 50 ms) and the
  # slab's bulk is at rest; the nodes of the inverted tets do not settle (50 over 1 cm/s, up to
  # 0.31 m/s), with the spheres or without
  print(f"load {load.mean():.4f} N, spread {np.ptp(load) * 1e3:.2f} mN, median speed {np.median(speed) * 1e3:.3f} mm/s, "
        f"{(speed > 0.01).sum()} nodes over 1 cm/s, fastest {speed.max():.2f} m/s")
  assert load.mean() > 5.0 and np.ptp(load) < 0.01 * load.mean(), (load.mean(), np.ptp(load))
  assert np.median(speed) < 1e-3, np.median(speed)


def test_pairs_of_one_sponge_near_at_rest_are_skipped_and_no_others():
  """The rest-distance skip alone: a surface node moved to 0.3 spacings of another (their spheres
  overlap by half) pushes nothing when both are of one sponge and 1 spacing apart at rest, and
  pushes when they are 3 spacings apart at rest or of two sponges."""
  sim = mjsponge.load(STACK, device="cpu")
  sim.step(1)  # the substep's inverse masses
  ss, model = sim.sponge_state, sim.sponge_model
  rest = model.rest_d.numpy()
  surf = ss.surfaces.surf.node.numpy()
  order = np.sort(surf)  # the nodes picked below by node id, not by the surface's (Morton) order
  bottom, top = (sim.sponges[n].block for n in ("bottom", "top"))
  spacing = 0.01
  ontop = [k for k in order if bottom.start <= k < bottom.stop and rest[k, 2] > rest[bottom.start : bottom.stop, 2].max() - 1e-6]
  a = min(ontop, key=lambda k: np.linalg.norm(rest[k, :2] - rest[ontop, :2].mean(0)))

  def push_between(b):
    x = rest.copy()
    x[top.start : top.stop, 0] += 0.1  # the upper sponge's lower face rests within reach of the lower's upper face
    x[b] = x[a] + np.array([0.3 * spacing, 0.0, 0.0])
    ss.x_prev.assign(x.astype(np.float32))
    ss.dx.zero_()
    ss.surfaces.refit(ss)
    ss.surfaces.push(model, ss)
    corr = ss.surfaces.corr.numpy()
    slot = {k: s for s, k in enumerate(surf)}
    return corr[slot[a]], corr[slot[b]]

  def partner(dist, first, last):
    return next(k for k in order if first <= k < last and k != a and abs(np.linalg.norm(rest[k] - rest[a]) - dist * spacing) < 1e-4)

  ca, cb = push_between(partner(1.0, bottom.start, bottom.stop))
  assert not ca.any() and not cb.any(), (ca, cb)
  for b in (partner(3.0, bottom.start, bottom.stop), next(k for k in order if top.start <= k < top.stop)):
    ca, cb = push_between(b)
    # apart along x, each by a share of the 0.3-spacing overlap (averaged with the other spheres b
    # now overlaps around a)
    assert ca[0] < -0.05 * spacing and cb[0] > 0.05 * spacing, (b, ca, cb)


def _one_box(size):
  return f"""<mujoco><extension><plugin plugin="mjsponge.sponge"/></extension>
<worldbody><body name="odd" pos="0 0 0.05"><plugin plugin="mjsponge.sponge"><config key="size" value="{size}"/>
  <config key="spacing" value="0.01"/></plugin></body></worldbody></mujoco>"""


def test_surface_triangles_the_spheres_do_not_cover_are_reported():
  """A box a whole number of spacings long has surface triangles half a spacing from their nearest
  corner, inside the spheres' 0.6; one of 4.3 x 3.1 x 2.7 cm has 24 triangles that reach 0.67
  spacings (measured, and checked against sampling each triangle), through which another node could
  pass: the load warns, naming the sponge."""
  import warnings

  with warnings.catch_warnings():
    warnings.simplefilter("error")
    sim = mjsponge.load(_one_box("0.02 0.02 0.01"), device="cpu")
  assert selfcontact.uncovered(sim.sponges["odd"].block.lattice).max() == pytest.approx(0.5, abs=1e-6)
  with pytest.warns(UserWarning, match=r"sponge 'odd': \d+ of its \d+ surface triangles reach up to 0.6[5-9]") as rec:
    sim = mjsponge.load(_one_box("0.0215 0.0155 0.0135"), device="cpu")
  assert "sponge 'odd': 24 of its 208 surface triangles" in str(rec[0].message)


def test_candidates_gathered_once_per_solve_find_what_a_query_per_iteration_finds():
  """Two sponges resting on each other, 100 steps: with each solve's candidates kept
  (`selfcontact.Pairs`) and with no room for any (every node with candidates then asks the BVH in
  each iteration, as before the candidates), the positions agree bit for bit."""
  import warp as wp

  sims = [mjsponge.load(STACK, device="cpu") for _ in range(2)]
  sc = sims[1].sponge_state.surfaces
  sc.pairs.item = wp.zeros((sc.pairs.count.shape[0], 0), dtype=int, device="cpu")
  for s in sims:
    s.step(100)
  kept, queried = (s.sponge_state.surfaces.pairs.count.numpy() for s in sims)
  assert kept.max() > 0 and kept.min() == 0, "no candidates: the sponges are not in contact"
  assert np.abs(sims[0].sponge_state.surfaces.corr.numpy()).max() > 0, "no pushes in the last iteration"
  assert (queried == -1).sum() == (kept > 0).sum(), "the nodes with candidates did not ask the BVH"
  np.testing.assert_array_equal(sims[0].sponge_state.x.numpy(), sims[1].sponge_state.x.numpy())


def test_sponge_contact_off_drops_the_search_and_the_contacts():
  """`sponge_contact="off"`: a lone sponge dropped on a table moves as with the key on, bit for
  bit (its surface met nothing either way), without a surface to search; with the bottom sponge of
  a stack off, the top one (on) sinks into it instead of resting on it."""
  drop = (MODELS / "sponge_drop.xml").read_text()
  off = drop.replace('<config key="damping" value="5"/>', '<config key="damping" value="5"/><config key="sponge_contact" value="off"/>')
  assert off != drop
  sims = [mjsponge.load(x, device="cpu") for x in (drop, off)]
  for s in sims:
    s.step(60)  # 0.12 s: it falls 3 cm onto the table in about 0.08 s
  assert sims[0].sponge_state.surfaces.nsurf > 0 and sims[1].sponge_state.surfaces.nsurf == 0
  assert sims[1].sponge_state.surfaces.bvh is None
  np.testing.assert_array_equal(sims[0].sponges["sponge"].positions(), sims[1].sponges["sponge"].positions())
  assert sims[1].sponges["sponge"].velocities()[0][:, 2].min() > -0.5  # landed, not still falling
  # the bottom sponge, the first block, off: the surface list starts at the top sponge's nodes
  stack = STACK.replace('<config key="size" value="0.03 0.03 0.01"/>', '<config key="size" value="0.03 0.03 0.01"/><config key="sponge_contact" value="off"/>')
  assert stack != STACK
  sim = mjsponge.load(stack, device="cpu")
  assert sim.sponge_state.surfaces.nsurf == len(sim.sponges["top"].block.lattice.surface_nodes)
  bottom, top = sim.sponges["bottom"], sim.sponges["top"]
  sim.step(40)  # 5 mm of fall reached at about 0.03 s, then 0.05 s more
  inside = geometry.points_inside(bottom.positions()[0], bottom.block.lattice.surface, top.positions()[0], "cpu")
  assert inside.sum() > 0.1 * top.count, f"{inside.sum()} of {top.count} of the top sponge's nodes inside the bottom one"


def test_sponge_contact_takes_on_or_off():
  bad = STACK.replace('<config key="size" value="0.02 0.02 0.01"/>', '<config key="size" value="0.02 0.02 0.01"/><config key="sponge_contact" value="no"/>')
  with pytest.raises(mjsponge.ConfigError) as err:
    mjsponge.load(bad, device="cpu")
  for w in ("top", "sponge_contact", '"on" or "off"'):
    assert w in str(err.value), str(err.value)
