"""The sponges' surfaces against each other and against themselves (docs/physics.md, "Sponge
against sponge").

Every surface node carries a sphere of `RADIUS` spacings; two spheres that overlap push their
nodes apart along the line between them, each by its share of inverse mass, with the sponges'
friction on the relative slide of the substep. On a box's faces a surface node's nearest
neighbours lie 0.71 spacings away (the face centres of the body-centred lattice) and a surface
triangle's circumradius is half a spacing, so with spheres of 0.3 spacings (0.6 between two
centres) a node cannot pass through such a face between its corners, and corners that meet (the
arms of a U folding onto each other) meet node to node, which a node-against-triangle test
misses. (Not every gap is closed: two edges a spacing long crossing at their midpoints have
their ends 0.71 spacings apart.) A pair of the same sponge closer than `REST_APART` spacings at
rest is its own neighbourhood and never in contact, so a sponge does not push its own surface
apart; it takes a 70% compression of the surface for a pair that far apart at rest to touch.

The pairs come from one BVH over the spheres of every world (a group per world), refitted once
per solve at the predicted positions, its boxes grown by `REACH` spacings to cover the solve's
corrections within the substep (a node moved further is missed by the others' queries). Each
solve asks the BVH once per surface node, with its own box grown by `REACH` too, and keeps the
candidates that are not its rest neighbourhood (`Pairs`); the iterations then test only those.
As long as no node moves more than `REACH` within the solve, that finds the contacts a query
per iteration found, in the same order (the traversal is the same, the box larger). A node with
more than `MAX_PAIRS` candidates queries the BVH in every iteration instead.
Corrections are averaged over a node's contacts (Jacobi), then applied: per node, so the two
nodes of a pair with different numbers of contacts do not push equally.
"""

from __future__ import annotations

import warnings

import numpy as np
import warp as wp

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

RADIUS = 0.3  # spacings: the sphere of a surface node
# spacings: pairs of one sponge closer at rest never touch (their tets keep them apart). At 1.5,
# an 8 mm bar pressed 57% into a slab folded the slab's sides until nodes 1.6 spacings apart at
# rest met, and their pushes against the crushed tets there blew the slab apart
# (tests/test_selfcontact.py::test_a_bar_pressed_deep_into_a_slab_holds_steady)
REST_APART = 2.0
REACH = 0.3  # spacings a node may move within a solve and still find its contacts
# spacings: a point of a surface triangle this far from its nearest corner is covered by the
# corners' spheres against another node's (two radii)
COVER = 2 * RADIUS
# candidates kept per surface node and solve: a node on a face pressed flat against another
# face has about a dozen of the other's surface nodes within its grown box
MAX_PAIRS = 16


def uncovered(lat) -> np.ndarray:
  """(ntri,) how far, in spacings, each surface triangle of a lattice reaches from its nearest
  corner (the largest distance from a point of the triangle to the corner nearest it): the
  circumradius where no angle is obtuse; else the farther of the points where the two shorter
  edges' perpendicular bisectors cross the longest edge. Above COVER a node can pass through the
  triangle between the spheres of its corners."""
  x, t = lat.rest, lat.surface
  p0, p1, p2 = x[t[:, 0]], x[t[:, 1]], x[t[:, 2]]
  sq = np.sort(np.stack([np.sum((p1 - p2) ** 2, 1), np.sum((p2 - p0) ** 2, 1), np.sum((p0 - p1) ** 2, 1)], 1), 1)
  a2, b2, c2 = sq[:, 0], sq[:, 1], sq[:, 2]  # c the longest edge
  a, b, c = np.sqrt(a2), np.sqrt(b2), np.sqrt(c2)
  area2 = np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
  circum = a * b * c / np.maximum(2.0 * area2, 1e-30)
  # on the longest edge, b / (2 cos A) from the corner where b meets it (and a / (2 cos B) from the
  # other) is as far from that corner as from the opposite one
  with np.errstate(divide="ignore", invalid="ignore"):
    along = np.maximum(b2 * c / (b2 + c2 - a2), a2 * c / (a2 + c2 - b2))
  obtuse = c2 > a2 + b2
  return np.where(obtuse, along, circum) / lat.spacing


def warn_uncovered(lat, source: str, body: str):
  """Warns where a sponge's surface has triangles its contact spheres do not cover against a node
  of its own spacing (a finer sponge's spheres cover less: r_i + r_j)."""
  r = uncovered(lat)
  wide = r > COVER + 1e-6
  if wide.any():
    warnings.warn(
      f"mjsponge: {source}: sponge '{body}': {int(wide.sum())} of its {len(r)} surface triangles reach up to "
      f"{r.max():.2f} spacings from their nearest corner, past the {COVER:.1f} its contact spheres cover, so another "
      f"sponge (or a fold of this one) can pass through them there (a box whose size is a whole number of spacings has none)",
      stacklevel=2,
    )


@wp.struct
class SurfaceNodes:
  """The surface nodes of every sponge, shared by the worlds."""

  node: wp.array(dtype=int)  # (nsurf,) node ids within a world
  radius: wp.array(dtype=float)  # (nsurf,) sphere radius, m
  reach: wp.array(dtype=float)  # (nsurf,) BVH box growth, m
  apart: wp.array(dtype=float)  # (nsurf,) rest distance below which a pair of one sponge is skipped, m


@wp.struct
class Pairs:
  """One solve's candidate contacts of every world's surface nodes (`gather_pairs`)."""

  bvh: wp.uint64  # the spheres' BVH, a group per world
  root: wp.array(dtype=int)  # (nworld,) each world's group root in it (`group_roots`)
  item: wp.array2d(dtype=int)  # (nworld * nsurf, MAX_PAIRS) candidate surface nodes, indices within a world
  count: wp.array(dtype=int)  # (nworld * nsurf,) candidates; -1: more than MAX_PAIRS, the BVH is asked each iteration


@wp.kernel
def node_bounds(
  surf: SurfaceNodes,
  nnode: int,
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),
  lowers_out: wp.array(dtype=wp.vec3),
  uppers_out: wp.array(dtype=wp.vec3),
):
  worldid, s = wp.tid()
  nsurf = surf.node.shape[0]
  i = worldid * nnode + surf.node[s]
  g = wp.vec3(surf.radius[s] + surf.reach[s])
  p = x_prev[i] + dx[i]
  lowers_out[worldid * nsurf + s] = p - g
  uppers_out[worldid * nsurf + s] = p + g


@wp.func
def _may_touch(surf: SurfaceNodes, sponge: wp.array(dtype=int), rest: wp.array(dtype=wp.vec3), s: int, t: int):
  """Whether surface nodes s and t may be in contact: not the same node, and not one sponge's pair
  closer at rest than REST_APART (its tets keep them apart)."""
  if t == s:
    return False
  k = surf.node[s]
  kj = surf.node[t]
  if sponge[kj] == sponge[k] and wp.length(rest[k] - rest[kj]) < wp.max(surf.apart[s], surf.apart[t]):
    return False
  return True


@wp.kernel
def group_roots(bvh: wp.uint64, root_out: wp.array(dtype=int)):
  """Each world's group root: two binary searches over the leaves and a walk up the tree, found
  once, as the tree's shape never changes (refits move its boxes only)."""
  worldid = wp.tid()
  root_out[worldid] = wp.bvh_get_group_root(bvh, worldid)


@wp.kernel
def gather_pairs(
  surf: SurfaceNodes,
  sponge: wp.array(dtype=int),
  rest: wp.array(dtype=wp.vec3),
  nnode: int,
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),  # the solve's predicted displacements
  pairs: Pairs,  # out: item, count
):
  worldid, s = wp.tid()
  nsurf = surf.node.shape[0]
  row = worldid * nsurf + s
  i = worldid * nnode + surf.node[s]
  p = x_prev[i] + dx[i]
  g = wp.vec3(surf.radius[s] + surf.reach[s])
  cap = pairs.item.shape[1]
  n = int(0)
  q = wp.bvh_query_aabb(pairs.bvh, p - g, p + g, pairs.root[worldid])
  item = int(0)
  while wp.bvh_query_next(q, item):
    t = item - worldid * nsurf
    if _may_touch(surf, sponge, rest, s, t):
      if n < cap:
        pairs.item[row, n] = t
      n += 1
  if n > cap:
    n = -1
  pairs.count[row] = n


@wp.func
def _pair_push(
  surf: SurfaceNodes,
  friction: wp.array2d(dtype=float),
  base: int,
  fw: int,
  s: int,
  t: int,
  p: wp.vec3,
  wi: float,
  mu_i: float,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),
):
  """Surface node s's push out of t's sphere, and 1 where they overlap (else zeros)."""
  kj = surf.node[t]
  j = base + kj
  r = p - (x_prev[j] + dx[j])
  d = wp.length(r)
  contact = surf.radius[s] + surf.radius[t]
  if d >= contact or d <= 0.0:
    return wp.vec4(0.0)
  wj = inv_mass[j]
  share = wi / (wi + wj)
  n = r / d
  pen = contact - d
  c = n * (share * pen)
  # friction: the pair's slide within the substep, held up to mu times the push (Coulomb)
  slide = dx[base + surf.node[s]] - dx[j]
  slide = slide - n * wp.dot(slide, n)
  ls = wp.length(slide)
  if ls > 0.0:
    mu = wp.max(mu_i, friction[fw, kj])
    c = c - slide * (share * wp.min(1.0, mu * pen / ls))
  return wp.vec4(c[0], c[1], c[2], 1.0)


@wp.func
def push_node(
  surf: SurfaceNodes,
  sponge: wp.array(dtype=int),  # (nnode,) sponge of each node
  friction: wp.array2d(dtype=float),  # (1 or nworld, nnode)
  rest: wp.array(dtype=wp.vec3),  # (nnode,) load positions
  base: int,  # the world's first node in inv_mass, x_prev and dx (0 for views of one world's)
  pairs: Pairs,
  worldid: int,
  s: int,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),
):
  """Surface node s's push out of the spheres it overlaps, averaged over them."""
  nsurf = surf.node.shape[0]
  k = surf.node[s]
  i = base + k
  acc = wp.vec4(0.0)  # the pushes, and their count
  wi = inv_mass[i]
  if wi == 0.0:
    return wp.vec3(0.0)
  p = x_prev[i] + dx[i]
  fw = worldid % friction.shape[0]
  mu_i = friction[fw, k]
  row = worldid * nsurf + s
  ncand = pairs.count[row]
  if ncand >= 0:
    for c in range(ncand):
      acc += _pair_push(surf, friction, base, fw, s, pairs.item[row, c], p, wi, mu_i, inv_mass, x_prev, dx)
  else:
    ri = surf.radius[s]
    q = wp.bvh_query_aabb(pairs.bvh, p - wp.vec3(ri), p + wp.vec3(ri), pairs.root[worldid])
    item = int(0)
    while wp.bvh_query_next(q, item):
      t = item - worldid * nsurf
      if _may_touch(surf, sponge, rest, s, t):
        acc += _pair_push(surf, friction, base, fw, s, t, p, wi, mu_i, inv_mass, x_prev, dx)
  corr = wp.vec3(acc[0], acc[1], acc[2])
  if acc[3] > 1.0:
    corr = corr / acc[3]
  return corr


@wp.kernel
def push_apart(
  surf: SurfaceNodes,
  sponge: wp.array(dtype=int),
  friction: wp.array2d(dtype=float),
  rest: wp.array(dtype=wp.vec3),
  nnode: int,
  pairs: Pairs,
  inv_mass: wp.array(dtype=float),
  x_prev: wp.array(dtype=wp.vec3),
  dx: wp.array(dtype=wp.vec3),
  corr_out: wp.array(dtype=wp.vec3),  # (nworld * nsurf,)
):
  worldid, s = wp.tid()
  corr_out[worldid * surf.node.shape[0] + s] = push_node(surf, sponge, friction, rest, worldid * nnode, pairs, worldid, s, inv_mass, x_prev, dx)


@wp.kernel
def apply_push(surf: SurfaceNodes, nnode: int, corr: wp.array(dtype=wp.vec3), dx: wp.array(dtype=wp.vec3)):
  worldid, s = wp.tid()
  nsurf = surf.node.shape[0]
  i = worldid * nnode + surf.node[s]
  dx[i] = dx[i] + corr[worldid * nsurf + s]


def _morton_order(x: np.ndarray) -> np.ndarray:
  """The order of the points x (n, 3) along a Z-order curve over their bounding box, 10 bits an axis."""
  lo, hi = x.min(0), x.max(0)
  q = np.floor((x - lo) / np.maximum(hi - lo, 1e-12) * 1023.0).astype(np.int64)
  code = np.zeros(len(x), dtype=np.int64)
  for bit in range(10):
    for axis in range(3):
      code |= ((q[:, axis] >> bit) & 1) << (3 * bit + axis)
  return np.argsort(code, kind="stable")


class SelfContact:
  """The spheres, BVH and buffers of one simulation's sponge surfaces over `nworld` worlds.

  lowers, uppers: (nworld * nsurf,) the spheres' boxes; corr: (nworld * nsurf,) the pushes, m;
  pairs: the solve's candidates (`Pairs`), gathered at each refit.
  """

  def __init__(self, model, state, device):
    nworld = state.nworld
    node, radius, reach, apart = [], [], [], []
    for b in model.blocks:
      if b.config.get("sponge_contact", "on") == "off":
        continue  # its surface meets no sponge: no spheres, so no query finds it or asks
      # in Morton order of their rest positions, so that a warp's queries (one node per thread)
      # walk the same branches of the BVH instead of 32 different ones
      sn = b.lattice.surface_nodes[_morton_order(b.lattice.rest[b.lattice.surface_nodes])] + b.start
      h = b.lattice.spacing
      node.append(sn)
      radius.append(np.full(len(sn), RADIUS * h))
      reach.append(np.full(len(sn), REACH * h))
      apart.append(np.full(len(sn), REST_APART * h))
    s = SurfaceNodes()
    f32 = lambda a: wp.array(np.concatenate(a + [[]]).astype(np.float32), dtype=float, device=device)
    s.node = wp.array(np.concatenate(node + [[]]).astype(np.int32), dtype=int, device=device)
    s.radius, s.reach, s.apart = f32(radius), f32(reach), f32(apart)
    self.surf, self.nsurf, self.nnode = s, s.node.shape[0], model.nnode
    n = nworld * self.nsurf
    self.lowers = wp.zeros(n, dtype=wp.vec3, device=device)
    self.uppers = wp.zeros(n, dtype=wp.vec3, device=device)
    self.corr = wp.zeros(n, dtype=wp.vec3, device=device)
    self._sponge, self._rest = model.nodes.sponge, model.rest_d
    self.pairs = Pairs()
    self.pairs.root = wp.zeros(nworld, dtype=int, device=device)
    self.bvh = None  # no sponge meets sponges (every `sponge_contact` off): nothing to search
    if self.nsurf:
      groups = wp.array(np.repeat(np.arange(nworld, dtype=np.int32), self.nsurf), dtype=wp.int32, device=device)
      self._bounds(state, state.x, wp.zeros_like(state.x))
      # built once at the load positions; each solve refits it, with no allocation in the step
      self.bvh = wp.Bvh(self.lowers, self.uppers, groups=groups)
      self.pairs.bvh = self.bvh.id
      wp.launch(group_roots, dim=nworld, inputs=[self.bvh.id], outputs=[self.pairs.root], device=device)
    self.pairs.item = wp.zeros((n, MAX_PAIRS), dtype=int, device=device)
    self.pairs.count = wp.zeros(n, dtype=int, device=device)

  def _bounds(self, state, x_prev, dx):
    wp.launch(node_bounds, dim=(state.nworld, self.nsurf), inputs=[self.surf, self.nnode, x_prev, dx],
              outputs=[self.lowers, self.uppers], device=x_prev.device)

  def refit(self, state, gather: bool = True):
    """The BVH at the solve's predicted positions, and each surface node's candidates (gather:
    False marks every node's as too many, so that each iteration searches the BVH)."""
    if self.bvh is None:
      return
    self._bounds(state, state.x_prev, state.dx)
    self.bvh.refit()
    if not gather:
      self.pairs.count.fill_(-1)
      return
    wp.launch(gather_pairs, dim=(state.nworld, self.nsurf), inputs=[self.surf, self._sponge, self._rest, self.nnode, state.x_prev, state.dx],
              outputs=[self.pairs], device=state.x.device)

  def push(self, model, state):
    """One Jacobi pass: every surface node pushed out of the spheres it overlaps."""
    if self.bvh is None:
      return
    dev = state.x.device
    wp.launch(push_apart, dim=(state.nworld, self.nsurf),
              inputs=[self.surf, model.nodes.sponge, model.nodes.friction, model.rest_d, self.nnode, self.pairs, state.inv_mass,
                      state.x_prev, state.dx],
              outputs=[self.corr], device=dev)
    wp.launch(apply_push, dim=(state.nworld, self.nsurf), inputs=[self.surf, self.nnode, self.corr], outputs=[state.dx], device=dev)
