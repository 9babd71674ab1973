"""Live viewer: MuJoCo's passive viewer with the simulation running, the sponges and the water
drawn in (`mjsponge view SCENE`, or `view(sim)` from Python).

The pieces work without a window, for tests and for users' own viewers:
- `SceneBuilder(sim).draw(scn)` fills any `mujoco.MjvScene` with the sponges' deformed surfaces
  (one `mjGEOM_TRIANGLE` per surface triangle, coloured by saturation) and the water particles
  (spheres, subsampled to fit `scn.maxgeom`);
- `sync_mirror(sim, mirror, world)` copies world K's state into a host `mujoco.MjData`, which is
  what MuJoCo's viewer draws the bodies from;
- `hand_over(sim, mirror, world, ...)` copies what the viewer's user changed in that MjData (the
  control panel's ctrl, mouse perturbation forces in xfrc_applied, dragged mocap bodies) into the
  simulation.
`Viewer(sim)` puts them together around `mujoco.viewer.launch_passive`; `view(sim)` runs the loop.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Optional

import mujoco
import numpy as np
import warp as wp

# no kernel here is differentiated: without adjoints each module compiles in about half the time
wp.set_module_options({"enable_backward": False})

WATER_MODES = ("particles", "none")
DRY_RGB = (0.97, 0.72, 0.22)  # dry foam: yellow-orange
WET_RGB = (0.36, 0.21, 0.08)  # soaked: dark brown
WATER_RGBA = (0.22, 0.48, 0.90, 1.0)

KEY_SPACE = 32
KEY_BACKSPACE = 259  # mjKEY_BACKSPACE, GLFW_KEY_BACKSPACE
KEY_WATER = 297  # GLFW_KEY_F8: every letter is one of MuJoCo's viewer shortcuts (W: wireframe)

_IDENTITY = np.eye(3).ravel()


def _check_world(sim, world: int) -> int:
  world = int(world)
  if not 0 <= world < sim.nworld:
    raise ValueError(f"world must be in [0, {sim.nworld - 1}], got {world}")
  return world


def _check_water(water: str) -> str:
  if water not in WATER_MODES:
    raise ValueError(f"water must be one of {', '.join(WATER_MODES)}, got '{water}'")
  return water


# ------------------------------------------------------------------------------------------------
# Scene building


def triangle_frames(a: np.ndarray, b: np.ndarray, c: np.ndarray):
  """pos, size and mat of `mjGEOM_TRIANGLE` geoms with corners a, b, c ((n, 3) each).

  MuJoCo draws a triangle geom as the corners (0, 0, 0), (size[0], 0, 0), (0, size[1], 0) of its
  frame, which goes through `mat` as a general 3x3 transform: its columns here are the unit edges
  a->b and a->c and the unit normal (b - a) x (c - a), so that the corners land on a, b, c, the face
  is wound like (a, b, c) and the geom's z axis is its normal (the renderer culls and sorts by it).
  Returns (pos (n, 3) = a, size (n, 3), mat (n, 9) row-major).
  """
  a64, b64, c64 = (np.asarray(v, dtype=np.float64) for v in (a, b, c))
  e1, e2 = b64 - a64, c64 - a64
  l1 = np.linalg.norm(e1, axis=1)
  l2 = np.linalg.norm(e2, axis=1)
  n = np.cross(e1, e2)
  ln = np.linalg.norm(n, axis=1)
  tiny = 1e-30
  c0 = e1 / np.maximum(l1, tiny)[:, None]
  c1 = e2 / np.maximum(l2, tiny)[:, None]
  c2 = n / np.maximum(ln, tiny)[:, None]
  c2[ln <= tiny] = (0.0, 0.0, 1.0)  # a collapsed triangle draws as nothing; any axis will do
  mat = np.stack([c0, c1, c2], axis=2).reshape(-1, 9)  # mat[3 r + k] = column k, row r
  size = np.stack([l1, l2, np.zeros_like(l1)], axis=1)
  return np.asarray(a), size, mat


def triangle_vertices(geom) -> np.ndarray:
  """The three corners (3, 3) MuJoCo's renderer draws for an `mjGEOM_TRIANGLE` geom, in float64:
  pos, pos + size[0] * mat column 0, pos + size[1] * mat column 1."""
  pos = np.asarray(geom.pos, dtype=np.float64)
  mat = np.asarray(geom.mat, dtype=np.float64).reshape(3, 3)
  size = np.asarray(geom.size, dtype=np.float64)
  return np.stack([pos, pos + size[0] * mat[:, 0], pos + size[1] * mat[:, 1]])


def saturation_rgb(s: np.ndarray, dry=DRY_RGB, wet=WET_RGB) -> np.ndarray:
  """Colours (n, 3) for saturations s (n,): dry at 0, wet at 1, linear between."""
  s = np.clip(np.nan_to_num(np.asarray(s, dtype=np.float64)), 0.0, 1.0)[:, None]
  return np.asarray(dry) + (np.asarray(wet) - np.asarray(dry)) * s


class _SpongeMesh:
  """One sponge's surface triangles and the interior neighbours its surface nodes are coloured by."""

  def __init__(self, name, view):
    self.name, self.view = name, view
    self.tri = np.ascontiguousarray(view.surface_triangles(), dtype=np.int64)
    nnode = view.count
    surface = np.zeros(nnode, dtype=bool)
    surface[self.tri.ravel()] = True
    # a surface node's own saturation counts a kernel that reaches half outside the sponge, so a
    # soaked sponge would look half dry: it is drawn with at least the mean of its interior
    # lattice neighbours (as mjsponge's renderer does; of all its neighbours if it has none inside)
    t = view.tets()
    pairs = np.concatenate([t[:, [i, j]] for i in range(4) for j in range(4) if i != j]) if len(t) else np.zeros((0, 2), int)
    pairs = np.unique(pairs, axis=0)
    pairs = pairs[surface[pairs[:, 0]]]
    inner = ~surface[pairs[:, 1]]
    # nodes with no interior neighbour (edges and corners of the lattice) use all their neighbours
    has_inner = np.bincount(pairs[inner, 0], minlength=nnode) > 0
    pairs = pairs[inner | ~has_inner[pairs[:, 0]]]
    self.nbr_node = pairs[:, 0]
    self.nbr = pairs[:, 1]
    self.nbr_count = np.bincount(self.nbr_node, minlength=nnode)

  def node_saturation(self, s: np.ndarray) -> np.ndarray:
    """Drawn saturation of every node of one world, (nnode,)."""
    s = np.asarray(s, dtype=np.float64)
    if not len(self.nbr):
      return s
    mean = np.bincount(self.nbr_node, weights=s[self.nbr], minlength=len(s))
    has = self.nbr_count > 0
    out = s.copy()
    out[has] = np.maximum(s[has], mean[has] / self.nbr_count[has])
    return out


@wp.kernel
def _outside_surfaces(
  mesh: wp.uint64,  # the closed surfaces of all sponges of one world
  x_in: wp.array(dtype=wp.vec3),  # one world's particles
  outside_out: wp.array(dtype=wp.int32),
):
  k = wp.tid()
  q = wp.mesh_query_point_sign_winding_number(mesh, x_in[k], 1.0e6)
  outside_out[k] = wp.where(q.result and q.sign < 0.0, 0, 1)


class _Absorbed:
  """Which particles of one world lie inside a sponge's deformed surface (drawn or not)."""

  def __init__(self, sim, world: int):
    sm, fm = sim.sponge_model, sim.water_model
    nn, n = sm.nnode, fm.n
    self.sim, self.world = sim, world
    tris = np.concatenate([b.lattice.surface + b.start for b in sm.blocks]).astype(np.int32).ravel()
    with wp.ScopedDevice(sim.device):
      # live views of world K's nodes and particles: refit picks up the current positions
      self.points = sim.sponge_state.x[world * nn : (world + 1) * nn]
      self.x = sim.water_state.x_ordered[world * n : (world + 1) * n]
      self.mesh = wp.Mesh(points=self.points, indices=wp.array(tris, dtype=wp.int32))
      self.outside = wp.zeros(n, dtype=wp.int32)

  def outside_mask(self) -> np.ndarray:
    """(n,) bool over the world's particles in original order: True where outside every sponge."""
    with wp.ScopedDevice(self.sim.device):
      self.mesh.refit()
      wp.launch(_outside_surfaces, dim=len(self.x), inputs=[self.mesh.id, self.x], outputs=[self.outside])
    return self.outside.numpy().astype(bool)


def _world_of(view: wp.array, world: int) -> np.ndarray:
  """One world's rows of a (nworld, n) view, on the host (only that world is copied)."""
  return np.array(view[world].numpy())


class SceneBuilder:
  """Fills an `mjvScene` with a simulation's sponges and water, as they are in one world.

  After `draw(scn)`:
    sponge_geoms[name]: (first geom index, count) of the sponge's triangles in scn.geoms; each is
      `surface_triangles()[i]` of that sponge, in order (all of them unless `truncated`);
    water_geoms[name]: (first geom index, count) of the block's particle spheres;
    water_indices[name]: the particle indices (into `positions()[world]`) those spheres show;
    truncated: True when the sponges alone did not fit and some triangles were left out.

  Args:
    world: the world drawn.
    water: "particles" (spheres of radius `particle_radius`, default half the spacing) or "none".
    hide_absorbed: leave out the particles inside a sponge's surface (the opaque sponge hides
      them, but those near its faces would poke through it; leaving them out also saves geoms).
    reserve: geoms of scn left free (MuJoCo's viewer adds the user scene's geoms to its own
      scene, which holds the model's geoms and decorations too).
    max_particles: at most this many spheres (None: as many as fit).
  """

  def __init__(self, sim, world: int = 0, water: str = "particles", reserve: int = 0,
               max_particles: Optional[int] = None, particle_radius: Optional[float] = None, hide_absorbed: bool = True,
               dry_rgb=DRY_RGB, wet_rgb=WET_RGB, water_rgba=WATER_RGBA):
    self.sim = sim
    self.world = _check_world(sim, world)
    self.water = _check_water(water)
    self.reserve = int(reserve)
    self.max_particles = max_particles
    if particle_radius is None:
      particle_radius = 0.5 * sim.water_model.spacing if sim.water_model is not None else 0.0
    self.particle_radius = float(particle_radius)
    self.dry_rgb, self.wet_rgb = dry_rgb, wet_rgb
    self.water_rgba = np.asarray(water_rgba, dtype=np.float32)
    self._meshes = [_SpongeMesh(name, view) for name, view in sim.sponges.items()]
    self._absorbed = _Absorbed(sim, self.world) if hide_absorbed and sim.sponges and sim.fluids else None
    self.sponge_geoms: dict = {}
    self.water_geoms: dict = {}
    self.water_indices: dict = {}
    self.truncated = False

  @property
  def ntriangle(self) -> int:
    """Surface triangles of all sponges."""
    return sum(len(m.tri) for m in self._meshes)

  @property
  def nparticle(self) -> int:
    """Particles of all fluid blocks, per world."""
    return sum(v.count for v in self.sim.fluids.values())

  def toggle_water(self) -> str:
    """Switches between drawing the water as particles and not at all; returns the new mode."""
    self.water = WATER_MODES[(WATER_MODES.index(self.water) + 1) % len(WATER_MODES)]
    return self.water

  def water_subsample(self, budget: int) -> dict:
    """{block name: particle indices} drawn with room for `budget` spheres: every k-th particle of
    each block (of those outside the sponges, with hide_absorbed), with one k for all blocks."""
    if self.max_particles is not None:
      budget = min(budget, int(self.max_particles))
    if self.water != "particles" or not self.sim.fluids or budget <= 0:
      return {name: np.zeros(0, dtype=np.int64) for name in self.sim.fluids}
    if self._absorbed is not None:
      outside = self._absorbed.outside_mask()
      shown = {name: np.flatnonzero(outside[v.block.start : v.block.stop]) for name, v in self.sim.fluids.items()}
    else:
      shown = {name: np.arange(v.count, dtype=np.int64) for name, v in self.sim.fluids.items()}
    n = sum(len(i) for i in shown.values())
    stride = max(1, math.ceil(n / budget))
    return {name: idx[::stride].astype(np.int64) for name, idx in shown.items()}

  def draw(self, scn: mujoco.MjvScene, start: int = 0) -> int:
    """Writes the geoms into scn.geoms from index `start` on and sets scn.ngeom to the end;
    returns the number written."""
    w = self.world
    room = max(0, scn.maxgeom - start - self.reserve)
    i = start
    self.sponge_geoms, self.water_geoms, self.water_indices = {}, {}, {}
    self.truncated = False
    tri_type = mujoco.mjtGeom.mjGEOM_TRIANGLE
    for mesh in self._meshes:
      tri = mesh.tri
      if len(tri) > room - (i - start):
        tri = tri[: max(0, room - (i - start))]
        self.truncated = True
      first = i
      if len(tri):
        x = _world_of(mesh.view.positions(backend="warp"), w)
        s = mesh.node_saturation(_world_of(mesh.view.saturation(backend="warp"), w))
        pos, size, mat = triangle_frames(x[tri[:, 0]], x[tri[:, 1]], x[tri[:, 2]])
        rgba = np.ones((len(tri), 4), dtype=np.float32)
        rgba[:, :3] = saturation_rgb(s[tri].mean(axis=1), self.dry_rgb, self.wet_rgb)
        geoms = scn.geoms
        for k in range(len(tri)):
          g = geoms[i]
          mujoco.mjv_initGeom(g, tri_type, size[k], pos[k], mat[k], rgba[k])
          g.category = mujoco.mjtCatBit.mjCAT_DYNAMIC  # casts a shadow like a body would
          i += 1
      self.sponge_geoms[mesh.name] = (first, i - first)
    subsample = self.water_subsample(room - (i - start))
    sphere = mujoco.mjtGeom.mjGEOM_SPHERE
    size = np.array([self.particle_radius] * 3)
    for name, view in self.sim.fluids.items():
      idx = subsample[name]
      first = i
      if len(idx):
        x = _world_of(view.positions(backend="warp"), w)[idx]
        geoms = scn.geoms
        for k in range(len(idx)):
          mujoco.mjv_initGeom(geoms[i], sphere, size, x[k], _IDENTITY, self.water_rgba)
          i += 1
      self.water_geoms[name] = (first, i - first)
      self.water_indices[name] = idx
    scn.ngeom = i
    return i - start


def draw(sim, scn: mujoco.MjvScene, world: int = 0, water: str = "particles", **kwargs) -> SceneBuilder:
  """Fills scn (from geom 0) with the sponges and water of `world`; returns the SceneBuilder, which
  names what was drawn where (`sponge_geoms`, `water_geoms`, `water_indices`). Build a SceneBuilder
  once and call its `draw` for every frame instead: the sponges' neighbour tables are made once."""
  builder = SceneBuilder(sim, world, water, **kwargs)
  builder.draw(scn)
  return builder


# ------------------------------------------------------------------------------------------------
# The viewer's MjData and the user's inputs


def make_mirror(sim, world: int = 0) -> mujoco.MjData:
  """A host `mujoco.MjData` of `sim.mj_model` holding world K's state (see `sync_mirror`)."""
  mirror = mujoco.MjData(sim.mj_model)
  sync_mirror(sim, mirror, world)
  return mirror


def _row(arr, world: int) -> np.ndarray:
  return arr[world].numpy()


def sync_mirror(sim, mirror: mujoco.MjData, world: int = 0, forward: bool = True) -> None:
  """Copies world K's time, qpos, qvel, act, ctrl and mocap poses from `sim.data` into mirror,
  then runs `mujoco.mj_forward` on it (`mj_kinematics` with forward=False), so that the bodies are
  drawn where they are and mouse perturbations start from the right poses."""
  world = _check_world(sim, world)
  m, d = sim.mj_model, sim.data
  mirror.time = float(d.time.numpy()[world])
  mirror.qpos[:] = _row(d.qpos, world)
  mirror.qvel[:] = _row(d.qvel, world)
  if m.na:
    mirror.act[:] = _row(d.act, world)
  if m.nu:
    mirror.ctrl[:] = _row(d.ctrl, world)
  if m.nmocap:
    mirror.mocap_pos[:] = _row(d.mocap_pos, world)
    mirror.mocap_quat[:] = _row(d.mocap_quat, world)
  if forward:
    mujoco.mj_forward(m, mirror)
  else:
    mujoco.mj_kinematics(m, mirror)


def _write_rows(arr, rows, values) -> None:
  a = arr.numpy().copy()  # on the CPU numpy() is the live array itself
  a[rows] = values
  arr.assign(a)


def hand_over(sim, mirror: mujoco.MjData, world: int = 0, all_worlds: bool = False,
              ctrl_before: Optional[np.ndarray] = None, mocap_before: Optional[tuple] = None,
              force_was_on: bool = True) -> bool:
  """Copies the viewer user's inputs from mirror into the simulation, for the next steps.

  - ctrl (the control panel) into world K's `sim.data.ctrl`, or every world's with all_worlds;
    only if it differs from ctrl_before (the ctrl `sync_mirror` put there), when that is given,
    so that ctrl set by other code is left alone while nobody touches the panel;
  - xfrc_applied (mouse perturbation forces: the passive viewer's `sync()` zeroes the mirror's
    and applies `mjv_applyPerturbForce` to it) into world K's `sim.data.xfrc_applied`, if any is
    nonzero or force_was_on (a released drag is cleared once; then world K's xfrc_applied is
    left to other code);
  - mocap poses (a dragged mocap body: `mjv_applyPerturbPose`) into world K, the mocap bodies
    that differ from mocap_before ((pos, quat) from before the viewer's sync), or all if None.

  Returns whether a perturbation force is on (pass it as force_was_on next time).
  """
  world = _check_world(sim, world)
  m, d = sim.mj_model, sim.data
  if m.nu and (ctrl_before is None or np.any(mirror.ctrl != ctrl_before)):
    rows = slice(None) if all_worlds else world
    _write_rows(d.ctrl, rows, np.asarray(mirror.ctrl, dtype=np.float32))
  force = np.asarray(mirror.xfrc_applied, dtype=np.float32)
  on = bool(np.any(force != 0))
  if on or force_was_on:
    _write_rows(d.xfrc_applied, world, force)
  if m.nmocap:
    if mocap_before is None:
      moved = np.ones(m.nmocap, dtype=bool)
    else:
      moved = np.any(mirror.mocap_pos != mocap_before[0], axis=1) | np.any(mirror.mocap_quat != mocap_before[1], axis=1)
    if moved.any():
      for arr, src in ((d.mocap_pos, mirror.mocap_pos), (d.mocap_quat, mirror.mocap_quat)):
        a = arr.numpy().copy()
        a[world, moved] = src[moved]
        arr.assign(a)
  return on


# ------------------------------------------------------------------------------------------------
# The live viewer


class Keys:
  """What the viewer's keys asked for (set on the viewer's thread, read on the simulation's):
  space toggles `paused`; backspace asks for a reset and F8 for switching the water drawing, which
  `take("reset")` / `take("water")` answer once."""

  def __init__(self):
    self.paused = False
    self._pending = set()

  def press(self, keycode: int) -> None:
    if keycode == KEY_SPACE:
      self.paused = not self.paused
    elif keycode == KEY_BACKSPACE:
      self._pending.add("reset")
    elif keycode == KEY_WATER:
      self._pending.add("water")

  def take(self, what: str) -> bool:
    if what in self._pending:
      self._pending.discard(what)
      return True
    return False


def _check_display() -> None:
  """Raises RuntimeError if GLFW cannot start (no display, say): MuJoCo's viewer thread would end
  the process with a fatal error instead."""
  import warnings  # pylint: disable=import-outside-toplevel

  import glfw  # pylint: disable=import-outside-toplevel

  with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    try:
      ok = glfw.init()
    except Exception as e:  # pylint: disable=broad-except  # glfw.ERROR_REPORTING = "raise"
      ok, caught = False, caught + [e]
  if not ok:
    why = "; ".join(str(getattr(w, "message", w)) for w in caught) or "glfw.init() failed"
    raise RuntimeError(f"GLFW could not start: {why}")
  glfw.terminate()  # the viewer's thread starts GLFW itself


class Viewer:
  """MuJoCo's passive viewer on world K of a Simulation, for loops of one's own:

  ```python
  with mjsponge.viewer.Viewer(sim) as v:
    while v.is_running():
      if not v.paused:
        sim.step()
      v.sync()        # draw; hand the control panel's ctrl and mouse forces to the simulation
  ```

  Keys (in the window): space pauses (`paused`), backspace asks for a reset (`sync()` calls
  `sim.reset()`; so does the viewer's Reset button), F8 switches the water between particles and
  none. `view(sim)` is this loop in real time.
  """

  def __init__(self, sim, world: int = 0, water: str = "particles", all_worlds: bool = False,
               max_particles: Optional[int] = 20000, show_left_ui: bool = True, show_right_ui: bool = True):
    import mujoco.viewer  # pylint: disable=import-outside-toplevel,redefined-outer-name

    if sys.platform != "darwin":
      _check_display()
    self.sim = sim
    self.world = _check_world(sim, world)
    self.all_worlds = all_worlds
    self.mirror = make_mirror(sim, self.world)
    self.keys = Keys()
    self.status = ""  # a line shown under the time (an error, say)
    self._force_on = True
    self._rate = (time.perf_counter(), sim.times()[self.world], 0.0)  # wall, sim time, factor
    self._text_at, self._text_state = -1.0, None
    self.handle = mujoco.viewer.launch_passive(
      sim.mj_model, self.mirror, key_callback=self._key, show_left_ui=show_left_ui, show_right_ui=show_right_ui,
    )
    scn = self.handle.user_scn
    # the viewer appends these geoms to its own scene of the same size: leave room for the
    # model's geoms and the decorations (contacts, perturbation arrows, labels)
    reserve = min(scn.maxgeom // 2, 2 * sim.mj_model.ngeom + 2000)
    self.builder = SceneBuilder(sim, self.world, water, reserve=reserve, max_particles=max_particles)

  # runs on the viewer's thread: only set flags here
  def _key(self, keycode: int) -> None:
    self.keys.press(keycode)

  @property
  def paused(self) -> bool:
    return self.keys.paused

  @paused.setter
  def paused(self, value: bool) -> None:
    self.keys.paused = bool(value)

  def is_running(self) -> bool:
    return self.handle.is_running()

  def close(self) -> None:
    # the handle's close() and set_texts() reach the viewer's C++ object even after a Quit has
    # destroyed it: only while it runs
    if self.handle.is_running():
      self.handle.close()

  def __enter__(self):
    return self

  def __exit__(self, *exc):
    self.close()

  def reset(self) -> None:
    self.sim.reset()
    self.status = ""
    self._force_on = True
    self._rate = (time.perf_counter(), self.sim.times()[self.world], 0.0)

  def real_time_factor(self) -> float:
    """Simulated seconds per wall second, measured over about the last second (0 at first)."""
    return self._rate[2]

  def _measure(self, t_sim: float) -> None:
    wall0, sim0, factor = self._rate
    now = time.perf_counter()
    if now - wall0 >= 1.0 or t_sim < sim0:
      factor = max(0.0, t_sim - sim0) / (now - wall0) if t_sim >= sim0 else 0.0
      self._rate = (now, t_sim, factor)

  def sync(self) -> None:
    """Draws the current state and hands the viewer's inputs to the simulation (call it between
    steps): world K into the viewer's MjData, the sponges and water into `user_scn`,
    `viewer.sync()`, then ctrl, perturbation forces and dragged mocap bodies into `sim.data`."""
    if not self.handle.is_running():
      return
    if self.keys.take("water"):
      self.builder.toggle_water()
    if self.keys.take("reset"):
      self.reset()
    sim, w, mirror, h = self.sim, self.world, self.mirror, self.handle
    sync_mirror(sim, mirror, w)
    t_sim = float(mirror.time)
    self._measure(t_sim)
    ctrl_before = mirror.ctrl.copy()
    mocap_before = (mirror.mocap_pos.copy(), mirror.mocap_quat.copy())
    self.builder.draw(h.user_scn)
    self._show_text(t_sim)
    h.sync()
    if not h.is_running():
      return
    if t_sim > 0 and mirror.time == 0:  # the viewer's Reset button reset the MjData
      self.reset()
      return
    self._force_on = hand_over(sim, mirror, w, self.all_worlds, ctrl_before, mocap_before, self._force_on)

  def text(self, t_sim: float) -> tuple:
    """(labels, values) of the corner overlay: time, real-time factor, water, keys."""
    b = self.builder
    drawn = sum(len(v) for v in b.water_indices.values())
    if not self.sim.fluids:
      water = "none in the scene"
    elif b.water == "none":
      water = f"hidden ({b.nparticle} particles)"
    else:
      water = f"{drawn} of {b.nparticle} particles"
    rows = [("time", f"{t_sim:.3f} s"), ("real time", "paused" if self.paused else f"{self.real_time_factor():.2g}x"),
            ("water", water)]
    if self.sim.nworld > 1:
      rows.insert(0, ("world", f"{self.world} of {self.sim.nworld}" + (", ctrl to all" if self.all_worlds else "")))
    if self.status:
      rows.append(("", self.status))
    rows.append(("keys", "space pause, bksp reset, F8 water"))
    return "\n".join(r[0] for r in rows), "\n".join(r[1] for r in rows)

  def _show_text(self, t_sim: float) -> None:
    # set_texts waits for the render thread's frame: not more than twice a second, or on a change
    now = time.perf_counter()
    state = (self.paused, self.builder.water, self.status)
    if now - self._text_at < 0.5 and state == self._text_state:
      return
    self._text_at, self._text_state = now, state
    left, right = self.text(t_sim)
    if self.handle.is_running():
      self.handle.set_texts((None, mujoco.mjtGridPos.mjGRID_BOTTOMRIGHT, left, right))


def view(sim, world: int = 0, water: str = "particles", all_worlds: bool = False, speed: float = 1.0,
         max_particles: Optional[int] = 20000, seconds: Optional[float] = None) -> None:
  """Opens MuJoCo's viewer on world K of sim and runs the simulation live until the window is
  closed (or `seconds` of wall time pass): at most `speed` times real time, as fast as it goes
  if slower. The real-time factor is shown in the window's corner. A divergence pauses the
  simulation and shows the error; backspace resets."""
  from .simulation import SimulationDiverged  # pylint: disable=import-outside-toplevel

  frame = 1.0 / 60.0
  with Viewer(sim, world, water, all_worlds, max_particles) as v:
    print("mjsponge view: space pauses, backspace resets, F8 shows or hides the water; double-click a body, then "
          "ctrl + right drag pushes it (ctrl + left drag turns it)", file=sys.stderr)
    begin = time.perf_counter()
    anchor_wall, anchor_sim = begin, float(v.mirror.time)
    t_sim = anchor_sim
    while v.is_running() and (seconds is None or time.perf_counter() - begin < seconds):
      start = time.perf_counter()
      if v.paused or v.status:
        time.sleep(frame)
        anchor_wall, anchor_sim = time.perf_counter(), t_sim
      else:
        target = anchor_sim + (start - anchor_wall) * speed
        try:
          while t_sim < target and time.perf_counter() - start < 2 * frame:
            sim.step()
            t_sim += sim.timestep
        except SimulationDiverged as e:
          v.status = "diverged: backspace resets"
          print(f"mjsponge: {e}", file=sys.stderr)
        if t_sim < target - 0.1 * speed:  # behind real time: do not try to catch up later
          anchor_wall, anchor_sim = time.perf_counter(), t_sim
        spare = frame - (time.perf_counter() - start)
        if spare > 0 and t_sim >= target:
          time.sleep(spare)
      v.sync()
      t_sim = float(v.mirror.time)
      if t_sim < anchor_sim:  # reset
        anchor_wall, anchor_sim = time.perf_counter(), t_sim
