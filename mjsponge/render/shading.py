"""Shared pieces of the renderer's composite passes: camera, lights, sky, and the sponge surface.

Images are flat per world, shape (nworld, height * width), pixel (x, y) at y * width + x with y = 0
at the top, as MuJoCo Warp lays out its output. `dist` images hold the distance along each pixel's
ray to the first opaque surface (FAR where the ray meets nothing), so later passes can depth-test.
"""

from __future__ import annotations

import warp as wp

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

FAR = 1.0e10  # distance of a ray that meets nothing, m


@wp.struct
class View:
  """One camera in every world."""

  pos: wp.array(dtype=wp.vec3)  # (nworld,) camera position
  rot: wp.array(dtype=wp.mat33)  # (nworld,) columns: right, up, backward (MuJoCo's cam_xmat)
  ray: wp.array(dtype=wp.vec3)  # (height * width,) unit pixel directions in the camera frame
  width: int
  height: int
  focal: float  # pixels


@wp.struct
class Lights:
  """The model's lights (MuJoCo Warp data, this frame) plus the headlight."""

  count: int
  pos: wp.array2d(dtype=wp.vec3)  # (nworld, nlight) d.light_xpos
  dir: wp.array2d(dtype=wp.vec3)  # (nworld, nlight) d.light_xdir
  kind: wp.array(dtype=int)  # (nlight,) mjtLightType: 0 spot, 1 directional, else point
  cos_cutoff: wp.array(dtype=float)  # (nlight,)
  exponent: wp.array(dtype=float)
  diffuse: wp.array(dtype=wp.vec3)
  specular: wp.array(dtype=wp.vec3)
  active: wp.array(dtype=int)
  ambient: wp.vec3  # lights' ambient plus the headlight's
  head_diffuse: wp.vec3
  head_specular: wp.vec3


@wp.struct
class Look:
  """Colours and material constants of the composite passes (runtime values: no recompilation)."""

  sky_zenith: wp.vec3
  sky_horizon: wp.vec3
  sky_ground: wp.vec3
  sponge_color: wp.vec3  # dry foam albedo
  sponge_wet: wp.vec3  # albedo factor at full saturation
  sponge_scatter: wp.vec3  # tint of the light that wraps past the terminator (subsurface)
  sponge_wrap: float  # how far past the terminator light wraps, in units of n.l
  sponge_gloss: float  # specular weight of a saturated sponge's struts (0 when dry)
  pore_size: float  # m, mean pore spacing in the sponge's rest frame
  water_ior: float
  water_absorption: wp.vec3  # 1/m, per colour channel
  water_color: wp.vec3  # colour scattered back by deep water
  water_iso: float  # surface level of the normalised SPH density (1 in the bulk)
  water_step: float  # march step in units of the SPH support radius


@wp.func
def sky(look: Look, d: wp.vec3):
  """Environment seen along the world direction d (z up): what misses and reflections show."""
  if d[2] >= 0.0:
    return look.sky_horizon + (look.sky_zenith - look.sky_horizon) * wp.sqrt(d[2])
  return look.sky_horizon + (look.sky_ground - look.sky_horizon) * wp.sqrt(-d[2])


@wp.func
def world_ray(view: View, worldid: int, pix: int):
  return view.rot[worldid] @ view.ray[pix]


@wp.func
def project(view: View, worldid: int, p: wp.vec3):
  """Continuous pixel coordinates (x, y) of world point p and its depth along the view axis."""
  q = wp.transpose(view.rot[worldid]) @ (p - view.pos[worldid])
  z = -q[2]
  zs = wp.max(z, 1.0e-6)
  x = 0.5 * float(view.width) + view.focal * q[0] / zs - 0.5
  y = 0.5 * float(view.height) - view.focal * q[1] / zs - 0.5
  return wp.vec3(x, y, z)


@wp.func
def sample_image(img: wp.array2d(dtype=wp.vec3), worldid: int, width: int, height: int, x: float, y: float):
  """Bilinear lookup, clamped to the image."""
  xc = wp.clamp(x, 0.0, float(width - 1))
  yc = wp.clamp(y, 0.0, float(height - 1))
  x0 = wp.min(int(xc), width - 2)
  y0 = wp.min(int(yc), height - 2)
  x0 = wp.max(x0, 0)
  y0 = wp.max(y0, 0)
  x1 = wp.min(x0 + 1, width - 1)
  y1 = wp.min(y0 + 1, height - 1)
  fx = xc - float(x0)
  fy = yc - float(y0)
  top = img[worldid, y0 * width + x0] * (1.0 - fx) + img[worldid, y0 * width + x1] * fx
  bot = img[worldid, y1 * width + x0] * (1.0 - fx) + img[worldid, y1 * width + x1] * fx
  return top * (1.0 - fy) + bot * fy


# -- solids (MuJoCo Warp's output) ----------------------------------------------------------------


@wp.kernel
def unpack_solids(
  # In:
  view: View,
  look: Look,
  rgb_in: wp.array2d(dtype=wp.uint32),
  depth_in: wp.array2d(dtype=float),
  # Out:
  color_out: wp.array2d(dtype=wp.vec3),
  dist_out: wp.array2d(dtype=float),
):
  """MuJoCo Warp's packed colour and planar depth -> float colour and distance along the ray."""
  worldid, y, x = wp.tid()
  pix = y * view.width + x
  depth = depth_in[worldid, pix]
  if depth <= 0.0:
    # the renderer leaves misses at depth 0: show the sky the water reflects too
    color_out[worldid, pix] = sky(look, world_ray(view, worldid, pix))
    dist_out[worldid, pix] = FAR
    return
  c = rgb_in[worldid, pix]
  color_out[worldid, pix] = wp.vec3(
    float((c >> wp.uint32(16)) & wp.uint32(255)),
    float((c >> wp.uint32(8)) & wp.uint32(255)),
    float(c & wp.uint32(255)),
  ) * (1.0 / 255.0)
  dist_out[worldid, pix] = depth / wp.max(-view.ray[pix][2], 1.0e-6)


@wp.kernel
def blend_transparent(
  # In:
  width: int,
  rgb_in: wp.array2d(dtype=wp.uint32),
  depth_in: wp.array2d(dtype=float),
  alpha_in: wp.array2d(dtype=float),
  view: View,
  # In/out:
  color: wp.array2d(dtype=wp.vec3),
  dist: wp.array2d(dtype=float),
):
  """Lays the nearest see-through geom (rendered apart from the opaque ones) over the composite."""
  worldid, y, x = wp.tid()
  pix = y * width + x
  depth = depth_in[worldid, pix]
  a = alpha_in[worldid, pix]
  if depth <= 0.0 or a <= 0.0:
    return
  d = depth / wp.max(-view.ray[pix][2], 1.0e-6)
  if d >= dist[worldid, pix]:
    return
  c = rgb_in[worldid, pix]
  front = wp.vec3(
    float((c >> wp.uint32(16)) & wp.uint32(255)),
    float((c >> wp.uint32(8)) & wp.uint32(255)),
    float(c & wp.uint32(255)),
  ) * (1.0 / 255.0)
  color[worldid, pix] = color[worldid, pix] * (1.0 - a) + front * a


@wp.kernel
def to_uint8(
  width: int,
  color_in: wp.array2d(dtype=wp.vec3),
  image_out: wp.array4d(dtype=wp.uint8),
):
  worldid, y, x = wp.tid()
  c = color_in[worldid, y * width + x]
  for k in range(3):
    image_out[worldid, y, x, k] = wp.uint8(int(wp.clamp(c[k], 0.0, 1.0) * 255.0 + 0.5))


# -- sponge surface ------------------------------------------------------------------------------


@wp.kernel
def vertex_normals(
  # Model:
  nnode: int,
  tri: wp.array(dtype=wp.vec3i),  # (ntri,) node indices within one world, wound outwards
  # In:
  x: wp.array(dtype=wp.vec3),
  # Out:
  normal_out: wp.array(dtype=wp.vec3),
):
  """Area-weighted vertex normals, so the jagged lattice surface shades smoothly."""
  worldid, t = wp.tid()
  base = worldid * nnode
  i = tri[t]
  a = x[base + i[0]]
  n = wp.cross(x[base + i[1]] - a, x[base + i[2]] - a)
  wp.atomic_add(normal_out, base + i[0], n)
  wp.atomic_add(normal_out, base + i[1], n)
  wp.atomic_add(normal_out, base + i[2], n)


@wp.kernel
def edge_sums(
  nnode: int,
  edges: wp.array(dtype=wp.vec2i),  # (nedge,) surface edges within one world
  x_in: wp.array(dtype=wp.vec3),
  sum_out: wp.array(dtype=wp.vec3),
):
  worldid, e = wp.tid()
  base = worldid * nnode
  ab = edges[e]
  wp.atomic_add(sum_out, base + ab[0], x_in[base + ab[1]])
  wp.atomic_add(sum_out, base + ab[1], x_in[base + ab[0]])


@wp.kernel
def smooth_step(
  nnode: int,
  nodes: wp.array(dtype=int),  # (nsurf,) surface nodes within one world
  inv_degree: wp.array(dtype=float),  # (nsurf,)
  factor: float,
  sum_in: wp.array(dtype=wp.vec3),
  x: wp.array(dtype=wp.vec3),
):
  """One Taubin half-step (factor > 0 smooths, < 0 re-inflates): the lattice's faces are
  saw-toothed at the scale of the spacing, and the eye reads that as spikes, not as foam."""
  worldid, k = wp.tid()
  i = worldid * nnode + nodes[k]
  x[i] = x[i] + (sum_in[i] * inv_degree[k] - x[i]) * factor


@wp.kernel
def surface_saturation(
  nnode: int,
  offsets: wp.array(dtype=int),  # (nnode + 1,) CSR rows of the interior neighbours of each node
  neighbours: wp.array(dtype=int),
  saturation_in: wp.array(dtype=float),
  saturation_out: wp.array(dtype=float),
):
  """The saturation a surface node is drawn with: at least that of the layer beneath it.

  A surface node's saturation is measured over the half of its kernel inside the sponge
  (`couplings.pores.node_pressure`), so it reads a soaked sponge as full; the layer beneath still
  evens out the noise of the few particles that kernel half holds at coarse water.
  """
  worldid, k = wp.tid()
  base = worldid * nnode
  s = saturation_in[base + k]
  a = offsets[k]
  b = offsets[k + 1]
  if b > a:
    mean = float(0.0)
    for j in range(a, b):
      mean += saturation_in[base + neighbours[j]]
    s = wp.max(s, mean / float(b - a))
  saturation_out[base + k] = s


@wp.func
def _hash3(c: wp.vec3i):
  """Three pseudo-random numbers in [0, 1) for an integer lattice cell."""
  h = wp.uint32(c[0]) * wp.uint32(73856093) ^ wp.uint32(c[1]) * wp.uint32(19349663) ^ wp.uint32(c[2]) * wp.uint32(83492791)
  s = wp.rand_init(int(h))
  return wp.vec3(wp.randf(s), wp.randf(s), wp.randf(s))


@wp.kernel
def envelope_rise(
  nnode: int,
  edges: wp.array(dtype=wp.vec2i),  # (nedge,) surface edges within one world
  normal_in: wp.array(dtype=wp.vec3),  # area-weighted normals of the lattice surface
  x_in: wp.array(dtype=wp.vec3),
  rise_out: wp.array(dtype=float),  # zeroed: the most any neighbour stands out over the node, m
):
  worldid, e = wp.tid()
  base = worldid * nnode
  ab = edges[e]
  a = base + ab[0]
  b = base + ab[1]
  na = normal_in[a]
  nb = normal_in[b]
  la = wp.length(na)
  lb = wp.length(nb)
  if la > 0.0:
    wp.atomic_max(rise_out, a, wp.dot(x_in[b] - x_in[a], na) / la)
  if lb > 0.0:
    wp.atomic_max(rise_out, b, wp.dot(x_in[a] - x_in[b], nb) / lb)


@wp.kernel
def inflate_surface(
  nnode: int,
  nodes: wp.array(dtype=int),  # (nsurf,) surface nodes within one world
  offset: wp.array(dtype=float),  # (nsurf,) m, the most a node moves (its rise at rest)
  normal_in: wp.array(dtype=wp.vec3),  # area-weighted normals of the lattice surface
  rise_in: wp.array(dtype=float),  # (`envelope_rise`) this frame's rise of each node
  x: wp.array(dtype=wp.vec3),
):
  """Moves each surface node out to the envelope of its neighbours (see `envelope_offsets`).

  The boundary of a trimmed BCC lattice is an egg crate: corner (A) nodes on a flat face, the
  cell-centre (B) nodes between them half a spacing inside. Drawn as it is, a box shows a dimpled
  face whose normals swing by 45 degrees every half spacing (rows of highlights, dark patches)
  and a zigzag silhouette along every edge; smoothing it shrinks the box instead. The move is
  this frame's rise, capped by the rest one: a face pressed flat by a plate is not pushed
  through it, and no node goes further than it did at rest.
  """
  worldid, k = wp.tid()
  i = worldid * nnode + nodes[k]
  n = normal_in[i]
  ln = wp.length(n)
  if ln > 0.0:
    x[i] = x[i] + n * (wp.clamp(rise_in[i], 0.0, offset[k]) / ln)


@wp.kernel
def corner_normals(
  # Model:
  ntri: int,
  tri: wp.array(dtype=wp.vec3i),  # (ntri,) node indices within one world
  nnode: int,
  offsets: wp.array(dtype=int),  # (3 ntri + 1,) CSR rows: the triangles each corner's normal sums
  tris: wp.array(dtype=int),
  # In:
  x: wp.array(dtype=wp.vec3),
  # Out:
  normal_out: wp.array(dtype=wp.vec3),  # (nworld * 3 ntri,) at 3 f + k for corner k of face f
):
  """Area-weighted normals per triangle corner, over the corner's smoothing group: the faces
  around its node that meet the corner's face at a shallow angle (at rest). A box's faces shade
  flat up to its edges; summed across an edge, the normals of the nodes along it would differ
  (their fans do) and the edge would show as a row of bright and dark spots."""
  worldid, c = wp.tid()
  base = worldid * nnode
  n = wp.vec3(0.0)
  for j in range(offsets[c], offsets[c + 1]):
    t = tri[tris[j]]
    a = x[base + t[0]]
    n += wp.cross(x[base + t[1]] - a, x[base + t[2]] - a)
  normal_out[worldid * 3 * ntri + c] = n


@wp.kernel
def smooth_saturation(
  nnode: int,
  edges: wp.array(dtype=wp.vec2i),  # (nedge,) surface edges within one world
  saturation_in: wp.array(dtype=float),
  sum_out: wp.array(dtype=float),
  count_out: wp.array(dtype=float),
):
  """Neighbour sums of the drawn saturation along the surface's edges (see `blend_saturation`)."""
  worldid, e = wp.tid()
  base = worldid * nnode
  ab = edges[e]
  wp.atomic_add(sum_out, base + ab[0], saturation_in[base + ab[1]])
  wp.atomic_add(sum_out, base + ab[1], saturation_in[base + ab[0]])
  wp.atomic_add(count_out, base + ab[0], 1.0)
  wp.atomic_add(count_out, base + ab[1], 1.0)


@wp.kernel
def blend_saturation(
  sum_in: wp.array(dtype=float),
  count_in: wp.array(dtype=float),
  saturation: wp.array(dtype=float),
):
  """Half the node's own saturation, half its surface neighbours' mean: the per-node estimate
  scatters by ~10% between corner and centre nodes, which shows as blotches on a wet face."""
  i = wp.tid()
  c = count_in[i]
  if c > 0.0:
    saturation[i] = 0.5 * saturation[i] + 0.5 * sum_in[i] / c


@wp.func
def _pores(p: wp.vec3):
  """Open-cell foam in units of the pore spacing: (pore mask 0..1, direction into the nearest pore).

  A Worley pattern: one jittered pore centre per unit cell, each with its own radius; the mask
  is 1 inside a pore, with a soft rim. Cost: 27 cells per call, whatever the scene.
  """
  cell = wp.vec3i(int(wp.floor(p[0])), int(wp.floor(p[1])), int(wp.floor(p[2])))
  best = float(1.0e9)
  to_centre = wp.vec3(0.0)
  radius = float(0.0)
  for i in range(-1, 2):
    for j in range(-1, 2):
      for k in range(-1, 2):
        c = wp.vec3i(cell[0] + i, cell[1] + j, cell[2] + k)
        r = _hash3(c)
        centre = wp.vec3(float(c[0]) + r[0], float(c[1]) + r[1], float(c[2]) + r[2])
        # each pore's size from a fourth, independent draw
        size = 0.3 + 0.25 * _hash3(wp.vec3i(c[2], c[0], c[1] + 7919))[0]
        q = centre - p
        d = wp.length(q) / size
        if d < best:
          best = d
          to_centre = q
          radius = size
  mask = 1.0 - wp.smoothstep(0.55, 1.0, best)
  return mask, to_centre / wp.max(radius, 1.0e-6)


# mean of the pore mask over a surface (a plane through the pattern), measured: what a pixel that
# covers many pores sees on average
PORE_MASK_MEAN = wp.constant(0.16)


@wp.func
def _pore_detail(footprint: float, spacing: float):
  """How much of a pore octave of `spacing` a pixel of `footprint` (m) resolves: 1 when the pixel
  is far smaller than a pore, 0 once it spans most of one (the octave then shows as its mean
  darkening instead of aliasing into speckle)."""
  return 1.0 - wp.smoothstep(0.5, 1.5, footprint / spacing)


@wp.func
def foam_light(
  lights: Lights,
  look: Look,
  worldid: int,
  cam_back: wp.vec3,
  p: wp.vec3,
  n: wp.vec3,
  view_dir: wp.vec3,
  albedo: wp.vec3,
  occlusion: float,
  gloss: float,
):
  """Matte foam: wrapped diffuse (light that enters the struts comes out past the terminator,
  tinted by the foam it crossed), no specular when dry, a broad dielectric sheen (white, Fresnel
  weighted) on wet struts. Lights read as MuJoCo Warp's renderer reads them, headlight included."""
  w = look.sponge_wrap
  scatter = wp.cw_mul(albedo, look.sponge_scatter)
  out = wp.cw_mul(albedo, lights.ambient) * occlusion
  cos_v = wp.clamp(-wp.dot(n, view_dir), 0.0, 1.0)
  fres = 0.04 + 0.96 * wp.pow(1.0 - cos_v, 5.0)
  for li in range(lights.count + 1):
    col = lights.head_diffuse
    spc = lights.head_specular
    to_light = cam_back
    atten = float(1.0)
    if li < lights.count:
      if lights.active[li] == 0:
        continue
      col = lights.diffuse[li]
      spc = lights.specular[li]
      ld = lights.dir[worldid, li]
      to_light = -ld
      if lights.kind[li] != 1:
        to_light = wp.normalize(lights.pos[worldid, li] - p)
        if lights.kind[li] == 0:
          c = wp.dot(-to_light, ld)
          if c < lights.cos_cutoff[li]:
            continue
          atten = wp.pow(wp.max(c, 0.0), lights.exponent[li])
    ndl = wp.dot(n, to_light)
    direct = wp.max(ndl, 0.0)
    wrapped = wp.max((ndl + w) / (1.0 + w), 0.0)
    # the direct part lights the albedo; what wraps beyond it has travelled through foam
    lit = albedo * direct + scatter * (wrapped - direct)
    out += wp.cw_mul(lit, col) * (atten * (0.35 + 0.65 * occlusion))
    if gloss > 0.0 and ndl > 0.0:
      hv = wp.normalize(to_light - view_dir)
      out += spc * (gloss * fres * atten * wp.pow(wp.max(wp.dot(n, hv), 0.0), 30.0))
  return out


@wp.kernel
def shade_sponge(
  # Model:
  nnode: int,
  mesh: wp.uint64,  # surface triangles of every world, grouped by world
  tri_global: wp.array(dtype=int),  # the mesh's vertex indices into x (flat over worlds)
  rest: wp.array(dtype=wp.vec3),  # (nnode,) node positions at load: the pores ride on these
  look: Look,
  # In:
  view: View,
  lights: Lights,
  normal_in: wp.array(dtype=wp.vec3),  # (nworld * 3 ntri,) corner normals (`corner_normals`)
  saturation_in: wp.array(dtype=float),
  # In/out:
  color: wp.array2d(dtype=wp.vec3),
  dist: wp.array2d(dtype=float),
):
  worldid, y, x = wp.tid()
  pix = y * view.width + x
  d = world_ray(view, worldid, pix)
  o = view.pos[worldid]
  root = wp.mesh_get_group_root(mesh, worldid)
  q = wp.mesh_query_ray(mesh, o, d, dist[worldid, pix], root)
  if not q.result:
    return
  f = q.face
  i0 = tri_global[3 * f + 0]
  i1 = tri_global[3 * f + 1]
  i2 = tri_global[3 * f + 2]
  u = q.u
  v = q.v
  w = 1.0 - u - v
  n = wp.normalize(normal_in[3 * f] * u + normal_in[3 * f + 1] * v + normal_in[3 * f + 2] * w)
  if wp.dot(n, d) > 0.0:
    n = -n
  base = worldid * nnode
  pr = rest[i0 - base] * u + rest[i1 - base] * v + rest[i2 - base] * w
  sat = wp.clamp(saturation_in[i0] * u + saturation_in[i1] * v + saturation_in[i2] * w, 0.0, 1.0)
  # the pixel's footprint on the surface, m: pore octaves finer than it fade to their mean
  footprint = q.t / view.focal / wp.max(-wp.dot(n, d), 0.25)
  ps = look.pore_size
  k1 = _pore_detail(footprint, ps)
  k2 = _pore_detail(footprint, 0.45 * ps)
  m1 = PORE_MASK_MEAN
  m2 = PORE_MASK_MEAN
  into = wp.vec3(0.0)
  into2 = wp.vec3(0.0)
  if k1 > 0.0:
    a1, into = _pores(pr / ps)
    m1 = PORE_MASK_MEAN + (a1 - PORE_MASK_MEAN) * k1
    into = into * k1
  if k2 > 0.0:
    a2, into2 = _pores(pr / (0.45 * ps) + wp.vec3(17.0, 5.0, 11.0))
    m2 = PORE_MASK_MEAN + (a2 - PORE_MASK_MEAN) * k2
    into2 = into2 * k2
  # pores are holes: their walls face away from the opening (a slight tilt of the normal) and
  # little light gets to the bottom (occlusion); the foam seen deep in a pore is more saturated
  n = wp.normalize(n - into * (0.25 * m1) - into2 * (0.15 * m2))
  if wp.dot(n, d) > 0.0:
    n = wp.normalize(n - d * (wp.dot(n, d) + 0.05))
  hole = wp.clamp(m1 + m2 * (1.0 - m1) * 0.7, 0.0, 1.0)
  occlusion = 1.0 - 0.75 * hole
  wet = wp.vec3(1.0) + (look.sponge_wet - wp.vec3(1.0)) * sat
  albedo = wp.cw_mul(look.sponge_color, wet)
  albedo = wp.cw_mul(albedo, wp.vec3(1.0) + (look.sponge_scatter - wp.vec3(1.0)) * (0.8 * hole))
  # water fills the struts' surface: wet foam takes a sheen, but not inside the pores
  gloss = look.sponge_gloss * sat * (1.0 - hole)
  p = o + d * q.t
  col = foam_light(lights, look, worldid, view.rot[worldid][:, 2], p, n, d, albedo, occlusion, gloss)
  color[worldid, pix] = col
  dist[worldid, pix] = q.t
