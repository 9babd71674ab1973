"""Offscreen rendering of every world: MuJoCo scene, porous sponges and ray-marched water.

One frame, for one camera in all worlds at once:
1. solids: MuJoCo Warp's batched ray tracer renders the MJCF scene (geoms, materials, lights)
   into colour and depth; see-through geoms (alpha < 1) get a pass of their own, laid over the
   composite at the end;
2. sponge: the lattice's outer triangles, a grouped Warp mesh over all worlds refitted each frame
   on a copy of the solver's nodes moved out to the lattice's envelope (flat faces, straight
   edges: `envelope_offsets`), are ray-cast against the solid depth and shaded as matte foam:
   wrapped diffuse, pores in the rest frame (faded to their mean where a pixel spans a pore),
   corner normals split at creases, darker with a faint sheen where saturated;
3. water: the SPH density field is ray-marched up to that depth (`raymarch.py`); particles with
   few neighbours weigh more in the field, so spray shows as drops of its own volume;
4. the result is clamped into uint8 (nworld, height, width, 3).

The camera is a named (or numbered) MJCF camera, or a free camera (`mujoco.MjvCamera`: lookat,
distance, azimuth, elevation); `None` takes the scene's first camera, or a default framing of the
whole scene (geoms, water, sponges) when it has none. The renderer brings its own camera to MuJoCo
Warp's, so nothing needs adding to the model.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
import weakref
from typing import Optional

import mujoco
import mujoco_warp as mjw
import numpy as np
import warp as wp

from . import raymarch, shading
from .bodies import RENDERED_GROUPS, body_camera
from ..grid import CellSort
from ..water.sph import cubic_w_host

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

MAX_SIZE = 8192  # pixels per side
DEFAULT_FOVY = 45.0  # degrees, MuJoCo's default
FREE_AZIMUTH, FREE_ELEVATION = 90.0, -30.0  # the default framing looks along +y, down 30 degrees
TAUBIN = (0.5, -0.53)  # smoothing and re-inflating factors of one Taubin iteration
_OBJ_GEOM = wp.constant(int(mujoco.mjtObj.mjOBJ_GEOM))


@dataclasses.dataclass
class Style:
  """Colours and optical constants of the composite passes (values, not code: no recompiling)."""

  sky_zenith: tuple = (0.50, 0.64, 0.82)
  sky_horizon: tuple = (0.86, 0.89, 0.93)
  sky_ground: tuple = (0.36, 0.36, 0.38)
  sponge_color: tuple = (0.98, 0.85, 0.38)  # dry foam
  sponge_wet: tuple = (0.72, 0.62, 0.40)  # colour factor at full saturation: darker, more saturated
  sponge_scatter: tuple = (1.0, 0.75, 0.45)  # colour factor of light that crossed foam (wrap, pores)
  sponge_wrap: float = 0.5  # light wraps past the terminator down to n.l = -wrap
  sponge_gloss: float = 0.15  # specular weight of a saturated sponge's wet struts; dry foam has none
  pore_size: float = 0.0022  # m, mean pore spacing in the sponge's rest frame
  water_ior: float = 1.33
  water_absorption: tuple = (16.0, 6.0, 3.0)  # 1/m per channel: 5 cm of water keeps 45/74/86 %
  water_color: tuple = (0.02, 0.16, 0.26)  # what deep water scatters back
  water_iso: float = 0.3  # surface level of the normalised density (1 in the bulk); low enough for thin sheets
  water_step: float = 0.2  # march step in SPH support radii
  spray_neighbours: float = 8.0  # particles with fewer neighbours within h are drawn as drops

  def look(self) -> shading.Look:
    lk = shading.Look()
    lk.sky_zenith, lk.sky_horizon, lk.sky_ground = (wp.vec3(*c) for c in (self.sky_zenith, self.sky_horizon, self.sky_ground))
    lk.sponge_color, lk.sponge_wet = wp.vec3(*self.sponge_color), wp.vec3(*self.sponge_wet)
    lk.sponge_scatter, lk.sponge_wrap = wp.vec3(*self.sponge_scatter), float(self.sponge_wrap)
    lk.sponge_gloss = float(self.sponge_gloss)
    lk.pore_size = float(self.pore_size)
    lk.water_ior = float(self.water_ior)
    lk.water_absorption, lk.water_color = wp.vec3(*self.water_absorption), wp.vec3(*self.water_color)
    lk.water_iso, lk.water_step = float(self.water_iso), float(self.water_step)
    return lk


# -- cameras ---------------------------------------------------------------------------------------


def free_camera_pose(cam: mujoco.MjvCamera):
  """(position, 3x3 frame with columns right, up, backward) of a free MuJoCo camera."""
  az, el = math.radians(cam.azimuth), math.radians(cam.elevation)
  fwd = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
  pos = np.asarray(cam.lookat, dtype=float) - cam.distance * fwd
  right = np.cross(fwd, [0.0, 0.0, 1.0])
  if np.linalg.norm(right) < 1e-9:  # looking straight up or down: keep MuJoCo's azimuth sense
    right = np.array([math.sin(az), -math.cos(az), 0.0])
  right /= np.linalg.norm(right)
  up = np.cross(right, fwd)
  return pos, np.stack([right, up, -fwd], axis=1)


def scene_bounds(sim) -> tuple:
  """(lo, hi) box around the scene at load: finite visible geoms, water and sponges."""
  mjm = sim.mj_model
  mjd = mujoco.MjData(mjm)
  mujoco.mj_kinematics(mjm, mjd)
  pts = []
  for g in range(mjm.ngeom):
    if mjm.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE or mjm.geom_group[g] > 2 or mjm.geom_rgba[g, 3] == 0:
      continue
    # the geom's own bounding box, turned into the world frame
    rot = mjd.geom_xmat[g].reshape(3, 3)
    c = mjd.geom_xpos[g] + rot @ mjm.geom_aabb[g, :3]
    half = np.abs(rot) @ mjm.geom_aabb[g, 3:]
    if np.all(np.isfinite(half)) and half.max() > 0:
      pts += [c - half, c + half]
  if sim.water_model is not None:
    pts.append(sim.water_model.x0.min(0))
    pts.append(sim.water_model.x0.max(0))
  if sim.sponge_model is not None:
    pts.append(sim.sponge_model.rest.min(0))
    pts.append(sim.sponge_model.rest.max(0))
  if not pts:
    c, e = np.asarray(mjm.stat.center), float(mjm.stat.extent)
    return c - 0.5 * e, c + 0.5 * e
  pts = np.asarray(pts)
  return pts.min(0), pts.max(0)


def action_bounds(sim) -> tuple:
  """(lo, hi) box around what moves at load: the sponges, the water and every geom of a body
  that is not welded to the world; the whole scene (`scene_bounds`) when there is none of them.
  Tanks, walls and floors are left out, so a tall wall does not shrink the sponge to a few pixels."""
  mjm = sim.mj_model
  pts = []
  if sim.water_model is not None:
    pts += [sim.water_model.x0.min(0), sim.water_model.x0.max(0)]
  if sim.sponge_model is not None:
    pts += [sim.sponge_model.rest.min(0), sim.sponge_model.rest.max(0)]
  mjd = mujoco.MjData(mjm)
  mujoco.mj_kinematics(mjm, mjd)
  for g in range(mjm.ngeom):
    b = mjm.geom_bodyid[g]
    if b == 0 or mjm.body_weldid[b] == 0 or mjm.geom_group[g] > 2 or mjm.geom_rgba[g, 3] == 0:
      continue
    rot = mjd.geom_xmat[g].reshape(3, 3)
    c = mjd.geom_xpos[g] + rot @ mjm.geom_aabb[g, :3]
    half = np.abs(rot) @ mjm.geom_aabb[g, 3:]
    if np.all(np.isfinite(half)):
      pts += [c - half, c + half]
  if not pts:
    return scene_bounds(sim)
  pts = np.asarray(pts)
  return pts.min(0), pts.max(0)


def default_camera(sim, fovy: float = DEFAULT_FOVY) -> mujoco.MjvCamera:
  """A free camera that frames what moves in the scene, sponges and water first (`action_bounds`):
  what `camera=None` uses when the MJCF has no camera."""
  lo, hi = action_bounds(sim)
  cam = mujoco.MjvCamera()
  cam.type = mujoco.mjtCamera.mjCAMERA_FREE
  cam.lookat[:] = 0.5 * (lo + hi)
  radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
  cam.distance = 1.05 * radius / math.sin(math.radians(0.5 * fovy))
  cam.azimuth, cam.elevation = FREE_AZIMUTH, FREE_ELEVATION
  return cam


def _camera_names(mjm) -> list:
  return [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_CAMERA, i) or f"#{i}" for i in range(mjm.ncam)]


def resolve_camera(sim, camera):
  """-> (MuJoCo camera id or -1, MjvCamera or None, fovy degrees)."""
  mjm = sim.mj_model
  if camera is None:
    if mjm.ncam:
      camera = 0
    else:
      return -1, default_camera(sim), DEFAULT_FOVY
  if isinstance(camera, mujoco.MjvCamera):
    if camera.type != mujoco.mjtCamera.mjCAMERA_FREE:
      raise ValueError(f"camera: only free MjvCameras (type mjCAMERA_FREE) can be rendered, got type {camera.type}")
    return -1, camera, DEFAULT_FOVY
  if isinstance(camera, str):
    cid = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cid < 0:
      names = ", ".join(f"'{n}'" for n in _camera_names(mjm)) or "none"
      raise ValueError(f"{sim.source}: no camera named '{camera}' (the scene's cameras: {names})")
  elif isinstance(camera, (int, np.integer)) and not isinstance(camera, bool):
    cid = int(camera)
    if not 0 <= cid < mjm.ncam:
      raise ValueError(f"{sim.source}: camera index {cid} out of range (the scene has {mjm.ncam} cameras)")
  else:
    raise TypeError(f"camera must be a camera name, an index, a mujoco.MjvCamera or None, got {camera!r}")
  name = _camera_names(mjm)[cid]
  if mjm.cam_projection[cid] != mujoco.mjtProjection.mjPROJ_PERSPECTIVE:
    raise ValueError(f"{sim.source}: camera '{name}' is orthographic; only perspective cameras are rendered")
  return cid, None, float(mjm.cam_fovy[cid])


def _check_size(name: str, value) -> int:
  if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
    raise TypeError(f"{name} must be an integer number of pixels, got {value!r}")
  if not 1 <= value <= MAX_SIZE:
    raise ValueError(f"{name} must be between 1 and {MAX_SIZE} pixels, got {value}")
  return int(value)


def _pixel_rays(width: int, height: int, focal: float) -> np.ndarray:
  """(height * width, 3) unit directions in the camera frame (x right, y up, looking along -z)."""
  ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
  d = np.stack([(xs + 0.5 - 0.5 * width) / focal, -(ys + 0.5 - 0.5 * height) / focal, -np.ones_like(xs)], -1)
  d /= np.linalg.norm(d, axis=-1, keepdims=True)
  return d.reshape(-1, 3).astype(np.float32)


@wp.kernel
def _camera_pose(
  # In:
  cam_id: int,
  cam_xpos_in: wp.array2d(dtype=wp.vec3),
  cam_xmat_in: wp.array2d(dtype=wp.mat33),
  free_pos: wp.vec3,
  free_rot: wp.mat33,
  # Out:
  pos_out: wp.array2d(dtype=wp.vec3),
  rot_out: wp.array2d(dtype=wp.mat33),
  view_pos_out: wp.array(dtype=wp.vec3),
  view_rot_out: wp.array(dtype=wp.mat33),
):
  worldid = wp.tid()
  p = free_pos
  r = free_rot
  if cam_id >= 0:
    p = cam_xpos_in[worldid, cam_id]
    r = cam_xmat_in[worldid, cam_id]
  pos_out[worldid, 0] = p
  rot_out[worldid, 0] = r
  view_pos_out[worldid] = p
  view_rot_out[worldid] = r


@wp.kernel
def _pixel_alpha(
  geom_alpha: wp.array(dtype=float),
  seg_in: wp.array2d(dtype=wp.vec2i),
  alpha_out: wp.array2d(dtype=float),
):
  worldid, pix = wp.tid()
  g = seg_in[worldid, pix][0]
  a = float(0.0)
  if g >= 0 and seg_in[worldid, pix][1] == _OBJ_GEOM:
    a = geom_alpha[g]
  alpha_out[worldid, pix] = a


CREASE_COS = math.cos(math.radians(40.0))  # faces meeting at more than this angle shade apart


def corner_groups(x: np.ndarray, tri: np.ndarray) -> tuple:
  """CSR (offsets (3 ntri + 1,), triangles) of the faces whose normals each triangle corner sums:
  those around the corner's node within 40 degrees of the corner's own face (at positions x)."""
  fn = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
  area = np.linalg.norm(fn, axis=1)
  unit = fn / np.maximum(area, 1e-30)[:, None]
  degenerate = area < 1e-6 * np.median(area)
  around = [[] for _ in range(int(tri.max()) + 1)]
  for t, (a, b, c) in enumerate(tri):
    around[a].append(t)
    around[b].append(t)
    around[c].append(t)
  offsets, tris = [0], []
  for t in range(len(tri)):
    for k in range(3):
      fan = np.asarray(around[tri[t, k]])
      keep = fan if degenerate[t] else fan[(unit[fan] @ unit[t] > CREASE_COS) | degenerate[fan]]
      tris.extend(keep.tolist())
      offsets.append(len(tris))
  return np.asarray(offsets, dtype=np.int32), np.asarray(tris, dtype=np.int32)


def vertex_normals(x: np.ndarray, tri: np.ndarray) -> np.ndarray:
  """Unit area-weighted normals of a triangle mesh's nodes, (len(x), 3)."""
  fn = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
  n = np.zeros_like(x)
  for k in range(3):
    np.add.at(n, tri[:, k], fn)
  return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def envelope_offsets(rest: np.ndarray, tri: np.ndarray, spacing: np.ndarray) -> tuple:
  """(surface nodes, offsets in m) that move a lattice's boundary out to its envelope.

  Each surface node goes out along its (area-weighted) normal to the tangent plane through its
  most outward surface neighbour: the recessed cell-centre nodes of a flat face rise into the
  plane of the face's corner nodes (half a spacing), those along an edge onto the edge's line
  (0.71 spacing); nodes of a curved face, whose neighbours fall away, stay where they are. A move
  is at most 0.9 of the node's spacing (`spacing`, per node): the drawn surface keeps within a
  spacing of the simulated nodes, and, at rest, covers the shape that was asked for.
  """
  nodes = np.unique(tri)
  normal = vertex_normals(rest, tri)
  edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
  edges = np.concatenate([edges, edges[:, ::-1]])
  rise = np.einsum("ij,ij->i", rest[edges[:, 1]] - rest[edges[:, 0]], normal[edges[:, 0]])
  top = np.zeros(len(rest))
  np.maximum.at(top, edges[:, 0], rise)
  return nodes, np.minimum(top, 0.9 * spacing)[nodes]


class Renderer:
  """Renders one camera of every world of a Simulation into (nworld, height, width, 3) uint8.

  Args:
    sim: the Simulation.
    camera: MJCF camera name or index, a free `mujoco.MjvCamera`, or None (the scene's first
      camera, else `default_camera(sim)`).
    width, height: image size in pixels.
    water, sponge: draw the fluid / the sponges (False leaves them out: for comparisons, or speed).
    smooth: Taubin smoothing iterations of the sponge's surface as drawn, after its nodes are
      moved out to the lattice's envelope (`envelope_offsets`; that alone gives flat faces and
      straight edges at rest); the simulated nodes are untouched.
    hide_pore_water: water inside a sponge shows only as the sponge's darkening (False: its
      particles are drawn as water too, as a film around a wet sponge).
    style: colours and optical constants (`Style`).
  """

  def __init__(self, sim, camera=None, width: int = 640, height: int = 480, *, water: bool = True,
               sponge: bool = True, smooth: int = 0, hide_pore_water: bool = True, style: Optional[Style] = None):
    self.width, self.height = _check_size("width", width), _check_size("height", height)
    self.sim = sim
    self.device = sim.device
    self.nworld = nw = sim.nworld
    self.style = style or Style()
    self.water = bool(water) and sim.water_model is not None
    self.sponge = bool(sponge) and sim.sponge_model is not None
    if isinstance(smooth, bool) or not isinstance(smooth, (int, np.integer)) or smooth < 0:
      raise ValueError(f"smooth must be a number of smoothing iterations >= 0, got {smooth!r}")
    self.smooth = int(smooth)
    self.hide_pore_water = bool(hide_pore_water)
    mjm = sim.mj_model
    npix = self.width * self.height
    self._rc = self._rc_all = None
    self._last_dist = None
    self._graph, self._frames_drawn = None, 0
    with wp.ScopedDevice(self.device):
      self._pos2 = wp.zeros((nw, 1), dtype=wp.vec3)
      self._rot2 = wp.zeros((nw, 1), dtype=wp.mat33)
      self._view = shading.View()
      self._view.pos = wp.zeros(nw, dtype=wp.vec3)
      self._view.rot = wp.zeros(nw, dtype=wp.mat33)
      self._view.width, self._view.height = self.width, self.height
      self.set_camera(camera)
      rays = _pixel_rays(self.width, self.height, self._view.focal)
      self._view.ray = wp.array(rays, dtype=wp.vec3)
      # see-through geoms: a second pass without them gives what lies behind
      alpha = mjm.geom_rgba[:, 3].copy()
      has_mat = mjm.geom_matid >= 0
      alpha[has_mat] = mjm.mat_rgba[mjm.geom_matid[has_mat], 3]
      see_through = (alpha < 1.0) & (alpha > 0.0) & np.isin(mjm.geom_group, RENDERED_GROUPS)
      if see_through.any():
        self._rc_all = body_camera(mjm, sim.data, nw, self.width, self.height, rays, self._pos2, self._rot2, seg=True)
        opaque = copy.copy(mjm)
        opaque.geom_group[see_through] = 31  # outside the rendered groups 0-2
        self._rc = body_camera(opaque, sim.data, nw, self.width, self.height, rays, self._pos2, self._rot2)
        self._geom_alpha = wp.array(np.where(see_through, alpha, 0.0).astype(np.float32), dtype=float)
        self._alpha = wp.zeros((nw, npix), dtype=float)
      else:
        self._rc_all = None
        self._rc = body_camera(mjm, sim.data, nw, self.width, self.height, rays, self._pos2, self._rot2)
      if self._rc is None:  # no opaque geom: all sky
        self._no_rgb = wp.zeros((nw, npix), dtype=wp.uint32)
        self._no_depth = wp.zeros((nw, npix), dtype=float)
      self._color = wp.zeros((nw, npix), dtype=wp.vec3)
      self._dist = wp.zeros((nw, npix), dtype=float)
      self._color_out = wp.zeros((nw, npix), dtype=wp.vec3)
      self._dist_out = wp.zeros((nw, npix), dtype=float)
      self._image = wp.zeros((nw, self.height, self.width, 3), dtype=wp.uint8)
      self._lights = self._make_lights()
      self._look = self.style.look()
      if sim.sponge_model is not None:
        self._setup_sponge()
      if sim.water_model is not None:
        self._setup_fluid()

  # -- setup -----------------------------------------------------------------------------------

  def set_camera(self, camera=None):
    """Points the renderer at another camera (same size); see the class docstring for values."""
    cid, free, fovy = resolve_camera(self.sim, camera)
    if self._graph is not False:
      self._graph = None  # the captured launches hold the old pose
    self.camera_id = cid
    self.free_camera = free
    if free is not None:
      pos, rot = free_camera_pose(free)
      self._free_pos, self._free_rot = wp.vec3(*pos), wp.mat33(*rot.ravel())
    else:
      self._free_pos, self._free_rot = wp.vec3(0.0), wp.mat33(np.eye(3).ravel())
    focal = 0.5 * self.height / math.tan(math.radians(0.5 * fovy))
    if self._view.ray is not None and abs(focal - self._view.focal) > 1e-6 * focal:
      rays = wp.array(_pixel_rays(self.width, self.height, focal), dtype=wp.vec3, device=self.device)
      self._view.ray = rays
      for rc in (self._rc, self._rc_all):
        if rc is not None:
          rc.set_rays(rays)
    self._view.focal = focal

  def _make_lights(self) -> shading.Lights:
    mjm, d = self.sim.mj_model, self.sim.data
    lt = shading.Lights()
    lt.count = int(mjm.nlight)
    lt.pos, lt.dir = d.light_xpos, d.light_xdir
    n = max(mjm.nlight, 1)

    def arr(values, dtype, fill):
      v = np.asarray(values, dtype=np.float32 if dtype is not int else np.int32)
      if mjm.nlight == 0:
        v = np.full((n,) + v.shape[1:], fill, dtype=v.dtype)
      return wp.array(v, dtype=dtype)

    lt.kind = arr(mjm.light_type, int, 1)
    lt.cos_cutoff = arr(np.cos(np.radians(mjm.light_cutoff)), float, 0.0)
    lt.exponent = arr(mjm.light_exponent, float, 0.0)
    lt.diffuse = arr(mjm.light_diffuse.reshape(-1, 3), wp.vec3, 0.0)
    lt.specular = arr(mjm.light_specular.reshape(-1, 3), wp.vec3, 0.0)
    lt.active = arr(mjm.light_active, int, 0)
    hl = mjm.vis.headlight
    amb = np.asarray(mjm.light_ambient).reshape(-1, 3).sum(0) + (np.asarray(hl.ambient) if hl.active else 0.0)
    lt.ambient = wp.vec3(*amb)
    lt.head_diffuse = wp.vec3(*(hl.diffuse if hl.active else (0.0, 0.0, 0.0)))
    lt.head_specular = wp.vec3(*(hl.specular if hl.active else (0.0, 0.0, 0.0)))
    return lt

  def _setup_sponge(self):
    s = self.sim.sponge_model
    tri = np.concatenate([b.lattice.surface + b.start for b in s.blocks]).astype(np.int32)
    ntri = len(tri)
    glob = (tri[None] + (np.arange(self.nworld, dtype=np.int32) * s.nnode)[:, None, None]).reshape(-1)
    self._tri = wp.array(tri, dtype=wp.vec3i)
    self._tri_global = wp.array(glob, dtype=int)
    groups = np.repeat(np.arange(self.nworld, dtype=np.int32), ntri)
    self._tri_groups = wp.array(groups, dtype=int)
    edges = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1), axis=0)
    nodes, degree = np.unique(edges, return_counts=True)
    self._edges = wp.array(edges.astype(np.int32), dtype=wp.vec2i)
    self._surf_nodes = wp.array(nodes.astype(np.int32), dtype=int)
    spacing = np.concatenate([np.full(b.lattice.nnode, b.lattice.spacing) for b in s.blocks])
    env_nodes, offsets = envelope_offsets(s.rest, tri, spacing)
    assert np.array_equal(env_nodes, nodes)
    self._offsets = wp.array(offsets.astype(np.float32), dtype=float)
    rest_drawn = s.rest.copy()
    rest_drawn[nodes] += vertex_normals(s.rest, tri)[nodes] * offsets[:, None]
    c_off, c_tris = corner_groups(rest_drawn, tri)
    self._corner_offsets = wp.array(c_off, dtype=int)
    self._corner_tris = wp.array(c_tris, dtype=int)
    self._corner_normals = wp.zeros(self.nworld * 3 * ntri, dtype=wp.vec3)
    self._rise = wp.zeros(self.nworld * s.nnode, dtype=float)
    self._sat_sum = wp.zeros(self.nworld * s.nnode, dtype=float)
    self._sat_count = wp.zeros(self.nworld * s.nnode, dtype=float)
    self._inv_degree = wp.array((1.0 / degree).astype(np.float32), dtype=float)
    self._edge_sum = wp.zeros(self.nworld * s.nnode, dtype=wp.vec3)
    # the mesh is refitted each frame on a smoothed copy of the solver's nodes
    self._x = wp.zeros(self.nworld * s.nnode, dtype=wp.vec3)
    self._mesh = wp.Mesh(points=self._x, indices=self._tri_global, groups=self._tri_groups)
    self._rest = wp.array(s.rest.astype(np.float32), dtype=wp.vec3)
    # interior lattice neighbours of the surface nodes, for the saturation they are drawn with
    surface = np.zeros(s.nnode, dtype=bool)
    pairs = []
    for b in s.blocks:
      surface[b.lattice.surface_nodes + b.start] = True
      t = b.lattice.tets + b.start
      pairs += [t[:, [i, j]] for i in range(4) for j in range(4) if i != j]
    pairs = np.unique(np.concatenate(pairs), axis=0)
    pairs = pairs[surface[pairs[:, 0]] & ~surface[pairs[:, 1]]]
    counts = np.bincount(pairs[:, 0], minlength=s.nnode)
    self._nbr_offsets = wp.array(np.concatenate([[0], np.cumsum(counts)]).astype(np.int32), dtype=int)
    self._nbrs = wp.array(pairs[:, 1].astype(np.int32) if len(pairs) else np.zeros(1, np.int32), dtype=int)
    self._saturation = wp.zeros(self.nworld * s.nnode, dtype=float)
    self._normals = wp.zeros(self.nworld * s.nnode, dtype=wp.vec3)

  def _setup_fluid(self):
    m = self.sim.water_model
    N = m.n * self.nworld
    ncell = m.grid.ncell * self.nworld
    p = raymarch.Particles()
    p.grid = m.grid
    p.n = m.n
    p.x = wp.zeros(N, dtype=wp.vec3)
    # one bucket past the cells holds the particles that are not drawn
    p.cell_start = wp.zeros(ncell + 1, dtype=int)
    p.cell_end = wp.zeros(ncell + 1, dtype=int)
    p.near = wp.zeros(ncell, dtype=wp.uint8)
    p.lo = wp.zeros(self.nworld, dtype=wp.vec3)
    p.hi = wp.zeros(self.nworld, dtype=wp.vec3)
    p.h = float(m.params.h)
    p.volume = float(m.spacing**3)  # mass / rho0
    p.w = wp.zeros(N, dtype=float)
    # a lone particle: a drop of its own volume, radius r, where its field crosses the surface level
    r = (3.0 / (4.0 * math.pi)) ** (1.0 / 3.0) * m.spacing
    p.spray_weight = max(float(self.style.water_iso / (p.volume * float(cubic_w_host(r, p.h)))), 1.0)
    p.spray_count = float(self.style.spray_neighbours)
    self._particles = p
    self._hidden_key = ncell
    self._cells = CellSort(m.grid, self.nworld, m.n, self.device, extra_cells=1)
    p.cell_start, p.cell_end = self._cells.cell_start, self._cells.cell_end
    self._hide = None
    if self.hide_pore_water and self.sim.sponge_model is not None:
      # the lattice's own surface, on the solver's nodes in place: what the physics calls inside
      self._hide = wp.Mesh(points=self.sim.sponge_state.x, indices=self._tri_global, groups=self._tri_groups)

  # -- per frame -------------------------------------------------------------------------------

  def _bin_fluid(self):
    m, p = self.sim.water_model, self._particles
    x = self.sim.water_state.x_ordered
    p.lo.fill_(wp.vec3(shading.FAR))
    p.hi.fill_(wp.vec3(-shading.FAR))
    hide = wp.uint64(0)
    if self._hide is not None:
      self._hide.refit()
      hide = self._hide.id
    c = self._cells
    wp.launch(raymarch.render_keys, dim=(self.nworld, m.n), inputs=[m.grid, m.n, p.h, self._hidden_key, hide, x],
              outputs=[c.keys, c.values, p.lo, p.hi])
    c.sort()
    p.near.zero_()
    wp.launch(raymarch.gather_mark, dim=m.n * self.nworld, inputs=[m.grid, m.n, self._hidden_key, c.keys, c.values, x],
              outputs=[p.x, p.near])
    wp.launch(raymarch.spray_weights, dim=m.n * self.nworld, inputs=[m.grid, m.n, self._hidden_key, c.keys, c.values, p],
              outputs=[p.w])

  def render_device(self) -> wp.array:
    """Renders the current state; returns the device image (nworld, height, width, 3) uint8.

    The array is the renderer's own and is overwritten by the next frame (no host copy: for RL
    observations on the GPU, wrap it with `wp.to_torch` or `wp.to_jax`). On CUDA the frame's
    launches are captured into a graph at the second call (the first builds MuJoCo Warp's render
    kernel, which cannot happen during a capture) and replayed after that.
    """
    if not self.device.is_cuda or self._graph is False:
      self._frame()
    elif self._graph is None:
      if self._frames_drawn == 0:
        self._frame()
      else:
        try:
          with wp.ScopedCapture(device=self.device) as cap:
            self._frame()
          self._graph = cap.graph
        except Exception as e:  # pylint: disable=broad-except
          warnings.warn(f"mjsponge render: CUDA graph capture failed ({e}); rendering without a graph")
          self._graph = False
          self._frame()
    if self._graph:
      wp.capture_launch(self._graph)
    self._frames_drawn += 1
    return self._image

  def _frame(self):
    sim = self.sim
    m, d = sim.model, sim.data
    nw, H, W = self.nworld, self.height, self.width
    dim = (nw, H, W)
    with wp.ScopedDevice(self.device):
      # poses of geoms, cameras and lights from the current qpos (after a step, data holds the
      # kinematics of the step's start)
      mjw.kinematics(m, d)
      mjw.com_pos(m, d)
      mjw.camlight(m, d)
      wp.launch(
        _camera_pose, dim=nw,
        inputs=[self.camera_id, d.cam_xpos, d.cam_xmat, self._free_pos, self._free_rot],
        outputs=[self._pos2, self._rot2, self._view.pos, self._view.rot],
      )
      rc = self._rc
      if rc is not None:
        rc.render(m)
        rgb, depth = rc.rgb, rc.depth
      else:
        rgb, depth = self._no_rgb, self._no_depth
      wp.launch(shading.unpack_solids, dim=dim, inputs=[self._view, self._look, rgb, depth],
                outputs=[self._color, self._dist])
      if self.sponge:
        s, ss = sim.sponge_model, sim.sponge_state
        wp.copy(self._x, ss.x)
        # out to the envelope along the lattice surface's own normals, then the drawn normals
        self._normals.zero_()
        wp.launch(shading.vertex_normals, dim=(nw, len(self._tri)), inputs=[s.nnode, self._tri, ss.x], outputs=[self._normals])
        self._rise.fill_(-shading.FAR)
        wp.launch(shading.envelope_rise, dim=(nw, self._edges.shape[0]), inputs=[s.nnode, self._edges, self._normals, ss.x],
                  outputs=[self._rise])
        wp.launch(shading.inflate_surface, dim=(nw, self._surf_nodes.shape[0]),
                  inputs=[s.nnode, self._surf_nodes, self._offsets, self._normals, self._rise], outputs=[self._x])
        for _ in range(self.smooth):
          for factor in TAUBIN:
            self._edge_sum.zero_()
            wp.launch(shading.edge_sums, dim=(nw, self._edges.shape[0]), inputs=[s.nnode, self._edges, self._x],
                      outputs=[self._edge_sum])
            wp.launch(shading.smooth_step, dim=(nw, self._surf_nodes.shape[0]),
                      inputs=[s.nnode, self._surf_nodes, self._inv_degree, factor, self._edge_sum], outputs=[self._x])
        wp.launch(shading.surface_saturation, dim=(nw, s.nnode),
                  inputs=[s.nnode, self._nbr_offsets, self._nbrs, ss.saturation], outputs=[self._saturation])
        self._sat_sum.zero_()
        self._sat_count.zero_()
        wp.launch(shading.smooth_saturation, dim=(nw, self._edges.shape[0]), inputs=[s.nnode, self._edges, self._saturation],
                  outputs=[self._sat_sum, self._sat_count])
        wp.launch(shading.blend_saturation, dim=nw * s.nnode, inputs=[self._sat_sum, self._sat_count], outputs=[self._saturation])
        ntri = len(self._tri)
        wp.launch(shading.corner_normals, dim=(nw, 3 * ntri),
                  inputs=[ntri, self._tri, s.nnode, self._corner_offsets, self._corner_tris, self._x],
                  outputs=[self._corner_normals])
        self._mesh.refit()
        wp.launch(
          shading.shade_sponge, dim=dim,
          inputs=[s.nnode, self._mesh.id, self._tri_global, self._rest, self._look, self._view, self._lights,
                  self._corner_normals, self._saturation],
          outputs=[self._color, self._dist],
        )
      color, dist = self._color, self._dist
      if self.water:
        self._bin_fluid()
        wp.launch(
          raymarch.shade_water, dim=dim,
          inputs=[self._look, self._view, self._lights, self._particles, self._color, self._dist],
          outputs=[self._color_out, self._dist_out],
        )
        color, dist = self._color_out, self._dist_out
      if self._rc_all is not None:
        ra = self._rc_all
        ra.render(m)
        wp.launch(_pixel_alpha, dim=(nw, H * W), inputs=[self._geom_alpha, ra.seg], outputs=[self._alpha])
        wp.launch(shading.blend_transparent, dim=dim, inputs=[W, ra.rgb, ra.depth, self._alpha, self._view],
                  outputs=[color, dist])
      wp.launch(shading.to_uint8, dim=dim, inputs=[W, color], outputs=[self._image])
      self._last_dist = dist

  def render(self) -> np.ndarray:
    """Renders the current state of every world: numpy (nworld, height, width, 3) uint8."""
    img = self.render_device().numpy()
    # on the CPU numpy() is a view of the device buffer, which the next frame overwrites
    return img.copy() if self.device.is_cpu else img

  def project(self, points, world: int = 0) -> np.ndarray:
    """Pixel coordinates of world points in the last frame: (n, 3) [x, y, depth along the view
    axis], x and y continuous with pixel (i, j) centred at (i, j) (the rays' convention)."""
    if self._last_dist is None:
      raise RuntimeError("project() needs a rendered frame: call render() first")
    pos = self._view.pos.numpy()[world]
    rot = self._view.rot.numpy()[world]
    q = (np.asarray(points, dtype=float).reshape(-1, 3) - pos) @ rot
    z = -q[:, 2]
    x = 0.5 * self.width + self._view.focal * q[:, 0] / z - 0.5
    y = 0.5 * self.height - self._view.focal * q[:, 1] / z - 0.5
    return np.stack([x, y, z], axis=1)

  def depth(self) -> np.ndarray:
    """Distance along the view axis to the nearest surface (water included) in the last frame, m,
    (nworld, height, width); inf where the ray met nothing."""
    dist = self._last_dist.numpy().reshape(self.nworld, self.height, self.width)
    planar = dist * (-self._view.ray.numpy()[:, 2].reshape(self.height, self.width))
    return np.where(dist >= 0.5 * shading.FAR, np.inf, planar)


_renderers = weakref.WeakKeyDictionary()


def _camera_key(camera):
  if isinstance(camera, mujoco.MjvCamera):
    return ("free", tuple(camera.lookat), camera.distance, camera.azimuth, camera.elevation)
  return camera


def render(sim, camera=None, width: int = 640, height: int = 480, **kwargs) -> np.ndarray:
  """Renders every world of `sim`: numpy (nworld, height, width, 3) uint8.

  The renderer for each (camera, size, options) is built on first use and kept with `sim`.
  kwargs: `water`, `sponge`, `style` as for `Renderer`.
  """
  cache = _renderers.setdefault(sim, {})
  key = (_camera_key(camera), width, height, tuple(sorted((k, repr(v)) for k, v in kwargs.items())))
  r = cache.get(key)
  if r is None:
    r = cache[key] = Renderer(sim, camera, width, height, **kwargs)
  return r.render()
