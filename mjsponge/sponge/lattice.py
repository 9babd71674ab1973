"""The sponge lattice: tetragonal disphenoid (BCC) honeycomb and its 24 conflict-free colours.

Nodes come in two grids, A at l (i, j, k) and B at l (i + 1/2, j + 1/2, k + 1/2). Each
tetrahedron joins one A-A edge along axis d1 and one B-B edge along d2; 12 classes come from
d1 (3) x d2 (2) x the side s = +-1/2 along the third axis d3 (2). Colour = (class,
(i_d1 + i_d2) mod 2): on an infinite lattice every node is in exactly one tet of each of the 24
colours, so each colour is a conflict-free parallel pass (docs/physics.md, "Sponge").
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import shapes

NCOLOR = 24


def classes():
  """The 12 classes as (d1, d2, d3, s) with s = +1 or -1 (meaning +-1/2), in colour order."""
  out = []
  for d1 in range(3):
    for d2 in range(3):
      if d2 == d1:
        continue
      d3 = 3 - d1 - d2
      for s in (1, -1):
        out.append((d1, d2, d3, s))
  return out


@dataclasses.dataclass
class Lattice:
  """A sponge lattice in its rest configuration (body frame).

  rest: (nnode, 3) node positions, m.
  tets: (ntet, 4) node indices, ordered p0..p3 as in docs/physics.md.
  tet_class: (ntet,) class index 0..11.
  qinv: (ntet, 3, 3) inverse rest edge matrices [p1 - p0 | p2 - p0 | p3 - p0]^-1, 1/m (F = I at rest).
  volumes: (ntet,) rest volumes, m^3 (l^3 / 12 inside; the tets that reach the surface differ).
  color: (ntet,) colour 0..23; tets sorted by colour; color_start (25,) offsets.
  surface: (ntri, 3) outward-facing boundary triangles; surface_nodes: node ids on the boundary.
  """

  spacing: float
  rest: np.ndarray
  tets: np.ndarray
  tet_class: np.ndarray
  qinv: np.ndarray
  volumes: np.ndarray
  color: np.ndarray
  color_start: np.ndarray
  surface: np.ndarray
  surface_nodes: np.ndarray

  @property
  def nnode(self):
    return len(self.rest)

  @property
  def ntet(self):
    return len(self.tets)

  def tet_volume(self) -> float:
    return float(self.volumes.sum())

  def node_volumes(self) -> np.ndarray:
    """(nnode,) a quarter of the volume of each tet a node belongs to, m^3."""
    out = np.zeros(self.nnode)
    np.add.at(out, self.tets.ravel(), np.repeat(self.volumes / 4.0, 4))
    return out


# nodes closer to the surface than this many spacings are moved onto it; a tet is kept when one
# of its nodes lies deeper (docs/physics.md: the tets that reach the surface keep at least a
# sixth of the regular tet's volume)
SNAP = 0.5
# the least volume of a tet at the surface, as a fraction of the regular tet's
MIN_VOLUME = 0.1


def build(shape: shapes.Shape, spacing: float) -> Lattice:
  """Lattice filling `shape` (body frame), its boundary on the shape's surface.

  A nodes lie on the corners of cells of pitch `spacing`, centred on the shape's bounding box,
  B nodes at the cell centres. Nodes within SNAP spacings of the surface, or outside it, move
  onto it; the tets kept are those with a node deeper than that, so every boundary face joins
  three moved nodes and the boundary is a triangulation of the surface.
  """
  half = np.asarray(shape.half, dtype=float)
  l = float(spacing)
  # the cells that cover the box and one more on each side: a kept tet reaches a spacing out
  ncell = np.maximum(np.ceil(2 * half / l - 1e-9).astype(int), 1) + 2
  origin = -0.5 * ncell * l
  na = ncell + 1
  nb = ncell
  a_count = int(np.prod(na))

  def a_id(i, j, k):
    return (i * na[1] + j) * na[2] + k

  def b_id(i, j, k):
    return a_count + (i * nb[1] + j) * nb[2] + k

  ia, ja, ka = (g.ravel() for g in np.meshgrid(*[np.arange(n) for n in na], indexing="ij"))
  ib, jb, kb = (g.ravel() for g in np.meshgrid(*[np.arange(n) for n in nb], indexing="ij"))
  pos = np.concatenate([
    np.stack([ia, ja, ka], 1) * l + origin,
    (np.stack([ib, jb, kb], 1) + 0.5) * l + origin,
  ])
  tets, tclass, tcolor = [], [], []
  for c, (d1, d2, d3, s) in enumerate(classes()):
    e1, e2, e3 = np.eye(3, dtype=int)[[d1, d2, d3]]
    # the A node a runs over every index whose tet stays inside the grids
    a = np.stack([ia, ja, ka], 1)
    off2 = e2 * 0 + (0 if s > 0 else -1) * e3  # B index of p2 relative to a
    off3 = -e2 + (0 if s > 0 else -1) * e3  # B index of p3
    a1 = a + e1
    b2 = a + off2
    b3 = a + off3
    ok = np.all(a1 < na, 1) & np.all((b2 >= 0) & (b2 < nb), 1) & np.all((b3 >= 0) & (b3 < nb), 1)
    a, a1, b2, b3 = a[ok], a1[ok], b2[ok], b3[ok]
    t = np.stack([a_id(*a.T), a_id(*a1.T), b_id(*b2.T), b_id(*b3.T)], 1)
    tets.append(t)
    tclass.append(np.full(len(t), c))
    tcolor.append(2 * c + (a[:, d1] + a[:, d2]) % 2)
  tets = np.concatenate(tets)
  tclass = np.concatenate(tclass)
  tcolor = np.concatenate(tcolor)
  dist = shape.distance(pos)
  reach = SNAP * l * (1.0 - 1e-6)  # a node half a spacing deep, as in a 1-spacing slab, stays
  deep = dist < -reach
  keep = deep[tets].any(1)
  tets, tclass, tcolor = tets[keep], tclass[keep], tcolor[keep]
  if len(tets) == 0:
    raise ValueError("the sponge shape holds no lattice tetrahedron; lower the spacing")
  used = np.unique(tets)
  remap = np.full(len(pos), -1)
  remap[used] = np.arange(len(used))
  tets = remap[tets]
  pos, deep = pos[used], deep[used]
  lattice_pos = pos.copy()
  target = pos.copy()
  target[~deep] = shape.project(pos[~deep], reach)
  order = np.argsort(tcolor, kind="stable")
  tets, tclass, tcolor = tets[order], tclass[order], tcolor[order]

  def edge_matrices(p):
    return np.stack([p[tets[:, i]] - p[tets[:, 0]] for i in (1, 2, 3)], -1)

  # the lattice's own orientation of each tet (classes differ in handedness)
  sign = np.sign(np.linalg.det(edge_matrices(lattice_pos)))
  # a moved node whose tets would turn (nearly) flat goes part of the way: faces slanted to the
  # lattice, or edges sharper than a spacing resolves
  part = np.ones(len(pos))
  for _ in range(30):
    pos = lattice_pos + part[:, None] * (target - lattice_pos)
    volumes = np.linalg.det(edge_matrices(pos)) * sign / 6.0
    flat = volumes < MIN_VOLUME * l**3 / 12.0
    if not flat.any():
      break
    part[np.unique(tets[flat])] *= 0.7
  if flat.any():
    raise ValueError(
      f"{int(flat.sum())} of the lattice's tets turn inside out on the shape's surface; "
      "lower the spacing (the shape has features thinner than it)"
    )
  edges = edge_matrices(pos)
  color_start = np.searchsorted(tcolor, np.arange(NCOLOR + 1))
  surface = boundary_triangles(pos, tets)
  return Lattice(l, pos, tets, tclass, np.linalg.inv(edges), volumes, tcolor, color_start, surface, np.unique(surface))


def boundary_triangles(pos: np.ndarray, tets: np.ndarray) -> np.ndarray:
  """Faces that belong to exactly one tet, wound so their normal points out of it."""
  faces = np.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 3, 2]], tets[:, [0, 1, 3]], tets[:, [0, 2, 1]]])
  opposite = np.concatenate([tets[:, 0], tets[:, 1], tets[:, 2], tets[:, 3]])
  key = np.sort(faces, 1)
  _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
  single = counts[inv.ravel()] == 1
  f, o = faces[single], opposite[single]
  n = np.cross(pos[f[:, 1]] - pos[f[:, 0]], pos[f[:, 2]] - pos[f[:, 0]])
  flip = np.einsum("ij,ij->i", n, pos[o] - pos[f[:, 0]]) > 0
  f[flip] = f[flip][:, [0, 2, 1]]
  return f
