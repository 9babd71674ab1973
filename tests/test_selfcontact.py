"""Sponges against each other and against themselves (docs/physics.md, "Sponge against sponge")."""

import numpy as np
import pytest

import mjsponge
from mjsponge import geometry
from mjsponge.sponge import selfcontact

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
  """The plates move in at 5 cm/s, 1.5 cm each: the slot (2 cm) closes at 1 cm and the arms are
  pressed against each other for the rest (without self-contact they pass through each other
  from 0.5 cm on)."""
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
  # the arms were pressed into contact (the slot closed) and kept a contact shell apart
  assert x[left, 0].max() > -0.01 and x[right, 0].min() < 0.01
  assert closest >= 2 * selfcontact.RADIUS * h * 0.9, f"closest approach {closest * 1e3} mm"
