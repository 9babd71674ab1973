"""Water: ray marching of the SPH density field through the neighbour grid (paper section 4).

Per pixel, the ray is marched from where it enters the water's bounding box up to the first opaque
surface (solids and sponge, from the `dist` image). The field is the normalised SPH density
phi(x) = sum_j (m / rho0) W(|x - x_j|, h), about 1 in the bulk, and the surface is phi = iso. Cells
with no particle in their 27-neighbourhood have phi = 0 exactly, so the march jumps over them
whole. At the first crossing the normal is the density gradient; the colour mixes the sky reflected
and the solid image seen through the refracted ray (looked up as a distance impostor), tinted by
the length of water the ray crossed.
"""

from __future__ import annotations

import warp as wp

from ..grid import Grid, cell_coords, cell_index, neighbour_cell, neighbourhood
from .shading import FAR, Lights, Look, View, project, sample_image, sky, world_ray
from ..water.sph import cubic_dw, cubic_w

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

MAX_STEPS = 4096  # per ray, a guard; a ray through the whole grid takes far fewer


@wp.struct
class Particles:
  """The fluid binned for rendering (the renderer's own sort, independent of the solver's)."""

  grid: Grid
  n: int  # particles per world
  x: wp.array(dtype=wp.vec3)  # sorted by cell, flat over worlds
  cell_start: wp.array(dtype=int)  # (nworld * ncell,)
  cell_end: wp.array(dtype=int)
  near: wp.array(dtype=wp.uint8)  # 1 where the cell or one of its neighbours holds a particle
  lo: wp.array(dtype=wp.vec3)  # (nworld,) particle bounds, padded by h
  hi: wp.array(dtype=wp.vec3)
  w: wp.array(dtype=float)  # weight of each particle in the field, in x's order (1 in the bulk)
  h: float  # kernel support radius, m
  volume: float  # m / rho0, m^3
  spray_weight: float  # weight of a particle with no neighbour: its drop holds its own volume
  spray_count: float  # neighbours within h below which a particle counts as spray (weight > 1)


# a direction with no special relation to lattice or box faces, for the inside test
_PROBE = wp.constant(wp.vec3(0.5377, 0.3211, 0.7795))


@wp.kernel
def render_keys(
  # Model:
  grid: Grid,
  n: int,
  h: float,
  hidden_key: int,  # one past the last cell of the last world
  hide_in: wp.uint64,  # grouped mesh of the sponges' lattice surfaces, 0: none
  # In:
  x_in: wp.array(dtype=wp.vec3),
  # Out:
  keys_out: wp.array(dtype=int),
  values_out: wp.array(dtype=int),
  lo_out: wp.array(dtype=wp.vec3),
  hi_out: wp.array(dtype=wp.vec3),
):
  """Cell keys for the render grid, and the bounds of the water drawn.

  Water held in a sponge's pores shows as the sponge's darkening; drawn as well, its surface
  would wrap the sponge in a film. Particles inside a sponge (the first surface a probe ray meets
  is seen from behind) get the key one past the last cell, which sorts them out of every range.
  """
  worldid, k = wp.tid()
  i = worldid * n + k
  p = x_in[i]
  values_out[i] = i
  if hide_in != wp.uint64(0):
    q = wp.mesh_query_ray(hide_in, p, wp.normalize(_PROBE), 1.0e6, wp.mesh_get_group_root(hide_in, worldid))
    if q.result and q.sign < 0.0:
      keys_out[i] = hidden_key
      return
  c = cell_coords(grid, p)
  keys_out[i] = cell_index(grid, worldid, c[0], c[1], c[2])
  wp.atomic_min(lo_out, worldid, p - wp.vec3(h))
  wp.atomic_max(hi_out, worldid, p + wp.vec3(h))


@wp.kernel
def gather_mark(
  grid: Grid,
  n: int,
  hidden_key: int,
  keys_in: wp.array(dtype=int),
  perm_in: wp.array(dtype=int),
  x_in: wp.array(dtype=wp.vec3),
  x_out: wp.array(dtype=wp.vec3),
  near_out: wp.array(dtype=wp.uint8),
):
  i = wp.tid()
  j = perm_in[i]
  p = x_in[j]
  x_out[i] = p
  if keys_in[i] == hidden_key:
    return
  nb = neighbourhood(grid, j // n, p, 1)
  for q in range(nb.count):
    near_out[neighbour_cell(grid, nb, q)] = wp.uint8(1)


@wp.kernel
def spray_weights(
  grid: Grid,
  n: int,
  hidden_key: int,
  keys_in: wp.array(dtype=int),
  perm_in: wp.array(dtype=int),
  fluid: Particles,
  w_out: wp.array(dtype=float),
):
  """Field weights: 1 in the bulk, rising to `spray_weight` for a particle alone in its kernel.

  Alone, a particle's field peaks at V W(0) (0.32 for a support of two spacings), barely over
  the surface level: spray would show as specks, or not at all. Weighted, a lone particle is a
  drop of about its own volume; a particle among `spray_count` or more neighbours (a surface
  layer has about half the bulk's ~30) keeps weight 1, so the bulk's surface does not move.
  """
  i = wp.tid()
  if keys_in[i] == hidden_key:
    w_out[i] = 0.0
    return
  worldid = perm_in[i] // n
  p = fluid.x[i]
  h2 = fluid.h * fluid.h
  count = float(0.0)
  nb = neighbourhood(grid, worldid, p, 1)
  for q in range(nb.count):
    cell = neighbour_cell(grid, nb, q)
    for j in range(fluid.cell_start[cell], fluid.cell_end[cell]):
      r = p - fluid.x[j]
      if j != i and wp.dot(r, r) < h2:
        count += 1.0
  lone = wp.clamp(1.0 - count / fluid.spray_count, 0.0, 1.0)
  w_out[i] = 1.0 + (fluid.spray_weight - 1.0) * lone


@wp.func
def density(f: Particles, worldid: int, p: wp.vec3):
  """(phi, grad phi) at p."""
  g = f.grid
  h = f.h
  h2 = h * h
  phi = float(0.0)
  grad = wp.vec3(0.0)
  nb = neighbourhood(g, worldid, p, 1)
  for q in range(nb.count):
    cell = neighbour_cell(g, nb, q)
    for j in range(f.cell_start[cell], f.cell_end[cell]):
      r = p - f.x[j]
      d2 = wp.dot(r, r)
      if d2 < h2:
        d = wp.sqrt(d2)
        wj = f.w[j]
        phi += wj * cubic_w(d, h)
        if d > 1.0e-9:
          grad += r * (wj * cubic_dw(d, h) / d)
  return phi * f.volume, grad * f.volume


@wp.func
def is_near(f: Particles, worldid: int, p: wp.vec3):
  g = f.grid
  u = (p - g.origin) * g.inv_cell
  if u[0] < 0.0 or u[1] < 0.0 or u[2] < 0.0:
    return False
  i = int(u[0])
  j = int(u[1])
  k = int(u[2])
  if i >= g.nx or j >= g.ny or k >= g.nz:
    return False
  return f.near[worldid * g.ncell + (i * g.ny + j) * g.nz + k] != wp.uint8(0)


@wp.func
def cell_exit(g: Grid, p: wp.vec3, d: wp.vec3):
  """Ray parameter at which the ray from p along d leaves p's grid cell."""
  cs = 1.0 / g.inv_cell
  t = float(FAR)
  for k in range(3):
    u = (p[k] - g.origin[k]) * g.inv_cell
    c = wp.floor(u)
    if d[k] > 1.0e-12:
      t = wp.min(t, ((c + 1.0) - u) * cs / d[k])
    elif d[k] < -1.0e-12:
      t = wp.min(t, (c - u) * cs / d[k])
  return t


@wp.func
def slab(o: wp.vec3, d: wp.vec3, lo: wp.vec3, hi: wp.vec3):
  """Entry and exit of the ray o + t d through box [lo, hi] (entry > exit: missed)."""
  t0 = float(0.0)
  t1 = float(FAR)
  for k in range(3):
    if wp.abs(d[k]) < 1.0e-12:
      if o[k] < lo[k] or o[k] > hi[k]:
        return wp.vec2(1.0, 0.0)
    else:
      a = (lo[k] - o[k]) / d[k]
      b = (hi[k] - o[k]) / d[k]
      t0 = wp.max(t0, wp.min(a, b))
      t1 = wp.min(t1, wp.max(a, b))
  return wp.vec2(t0, t1)


@wp.func
def refract(d: wp.vec3, n: wp.vec3, eta: float):
  """Refracted direction of unit d through a surface of unit normal n facing d's origin
  (total internal reflection gives the mirror direction)."""
  c = -wp.dot(d, n)
  k = 1.0 - eta * eta * (1.0 - c * c)
  if k < 0.0:
    return d + n * (2.0 * c)
  return wp.normalize(d * eta + n * (eta * c - wp.sqrt(k)))


@wp.func
def behind(
  view: View, worldid: int, color: wp.array2d(dtype=wp.vec3), dist: wp.array2d(dtype=float), look: Look,
  hit: wp.vec3, t: wp.vec3, length: float,
):
  """What the refracted ray t from hit sees: the solid image as a distance impostor.

  The ray is assumed to meet the solids after `length`; the point reached is projected into the
  image, and the solid found there gives a better length for one more projection.
  """
  if length >= 0.5 * FAR:
    return sky(look, t)
  lookup = hit + t * length
  for _it in range(2):
    s = project(view, worldid, lookup)
    if s[2] <= 0.0 or s[0] < -0.5 or s[1] < -0.5 or s[0] > float(view.width) - 0.5 or s[1] > float(view.height) - 0.5:
      return sky(look, t)
    px = wp.clamp(int(s[0] + 0.5), 0, view.width - 1)
    py = wp.clamp(int(s[1] + 0.5), 0, view.height - 1)
    pix = py * view.width + px
    ds = dist[worldid, pix]
    if ds >= 0.5 * FAR:
      return sky(look, t)
    solid = view.pos[worldid] + world_ray(view, worldid, pix) * ds
    lookup = hit + t * wp.length(solid - hit)
  s = project(view, worldid, lookup)
  return sample_image(color, worldid, view.width, view.height, s[0], s[1])


@wp.kernel
def shade_water(
  # Model:
  look: Look,
  # In:
  view: View,
  lights: Lights,
  fluid: Particles,
  color_in: wp.array2d(dtype=wp.vec3),
  dist_in: wp.array2d(dtype=float),
  # Out:
  color_out: wp.array2d(dtype=wp.vec3),
  dist_out: wp.array2d(dtype=float),
):
  worldid, y, x = wp.tid()
  pix = y * view.width + x
  col = color_in[worldid, pix]
  t_solid = dist_in[worldid, pix]
  t_out = t_solid
  o = view.pos[worldid]
  d = world_ray(view, worldid, pix)
  span = slab(o, d, fluid.lo[worldid], fluid.hi[worldid])
  t1 = wp.min(span[1], t_solid)
  if span[0] < t1:
    iso = look.water_iso
    step = look.water_step * fluid.h
    t = span[0]
    phi_prev, _g0 = density(fluid, worldid, o + d * t)
    inside = phi_prev >= iso
    t_first = float(-1.0)
    if inside:
      t_first = t
    t_enter = t
    thick = float(0.0)
    nstep = int(0)
    while t < t1 and nstep < MAX_STEPS:
      nstep += 1
      p = o + d * t
      if not is_near(fluid, worldid, p):
        # phi is 0 throughout this cell: jump to the next one
        if inside:
          thick += t - t_enter
          inside = False
        t = t + cell_exit(fluid.grid, p, d) + 1.0e-5 * fluid.h
        phi_prev = 0.0
        continue
      t_next = wp.min(t + step, t1)
      phi, _g = density(fluid, worldid, o + d * t_next)
      if not inside and phi >= iso:
        tc = t + (iso - phi_prev) / wp.max(phi - phi_prev, 1.0e-9) * (t_next - t)
        if t_first < 0.0:
          # the visible surface: bisect the bracket for a crisp silhouette
          a = t
          b = t_next
          for _k in range(5):
            mid = 0.5 * (a + b)
            pm, _gm = density(fluid, worldid, o + d * mid)
            if pm >= iso:
              b = mid
            else:
              a = mid
          tc = 0.5 * (a + b)
          t_first = tc
        inside = True
        t_enter = tc
      elif inside and phi < iso:
        tc = t + (phi_prev - iso) / wp.max(phi_prev - phi, 1.0e-9) * (t_next - t)
        thick += tc - t_enter
        inside = False
      phi_prev = phi
      t = t_next
    if inside:
      thick += t1 - t_enter
    if t_first >= 0.0:
      hit = o + d * t_first
      _p, grad = density(fluid, worldid, hit)
      n = -d
      gl = wp.length(grad)
      if gl > 1.0e-9:
        n = -grad / gl
      if wp.dot(n, d) > 0.0:
        n = -n
      cos_i = wp.clamp(-wp.dot(d, n), 0.0, 1.0)
      f0 = (look.water_ior - 1.0) / (look.water_ior + 1.0)
      f0 = f0 * f0
      fresnel = f0 + (1.0 - f0) * wp.pow(1.0 - cos_i, 5.0)
      r = d + n * (2.0 * cos_i)
      reflected = sky(look, r)
      for li in range(lights.count):
        if lights.active[li] == 0:
          continue
        to_light = -lights.dir[worldid, li]
        if lights.kind[li] != 1:
          to_light = wp.normalize(lights.pos[worldid, li] - hit)
        reflected += lights.specular[li] * (4.0 * wp.pow(wp.max(wp.dot(r, to_light), 0.0), 300.0))
      tr = refract(d, n, 1.0 / look.water_ior)
      seen = behind(view, worldid, color_in, dist_in, look, hit, tr, t_solid - t_first)
      transmit = wp.vec3(
        wp.exp(-look.water_absorption[0] * thick),
        wp.exp(-look.water_absorption[1] * thick),
        wp.exp(-look.water_absorption[2] * thick),
      )
      refracted = wp.cw_mul(seen, transmit) + wp.cw_mul(look.water_color, wp.vec3(1.0) - transmit)
      col = reflected * fresnel + refracted * (1.0 - fresnel)
      t_out = t_first
  color_out[worldid, pix] = col
  dist_out[worldid, pix] = t_out
