"""Animations for other renderers: a simulation written as a USD stage (usdview, Blender, Houdini,
Omniverse), through Pixar's usd-core (`pip install mjsponge[usd]`).

One world of the simulation, sampled once per frame (time code k = frame k):
  /World/Sponges/<name>  UsdGeom.Mesh: all lattice nodes as its points (`positions()[world]`),
                         the closed outer surface triangles (the lattice's, as the viewer draws
                         them) as fixed topology; primvars displayColor (dry to wet, by the
                         saturation the viewer shows) and saturation (the nodes' own, in [0, 1])
  /World/Water/<name>    UsdGeom.Points per fluid block: every particle (`positions()[world]`),
                         widths = the particle spacing; a particle inside a sponge's surface
                         (hide_absorbed: the sponge shows that water as its colour) or outside
                         the water's domain or not finite gets width 0, so the count stays fixed
  /World/WaterSurface/water  UsdGeom.Mesh (water="surface" or "both", `pip install mjsponge[hq]`):
                         the free surface of all the shown particles, reconstructed per frame by
                         splashsurf (mjsponge.render.surface); its topology changes from frame to
                         frame, so points, faceVertexCounts, faceVertexIndices and normals are all
                         time-sampled
  /World/Bodies/<name>   UsdGeom.Xform per body with geoms, posed from MuJoCo Warp's xpos/xquat
                         (as of the last step's kinematics, as the renderer draws them); its geoms
                         below it as Cube (box, scaled; a plane is a large thin one), Sphere
                         (ellipsoid: scaled), Capsule, Cylinder and Mesh prims
  /World/Cameras/<name>  UsdGeom.Camera per MJCF camera (same axes: looks along -z, y up)
  /World/Looks           UsdPreviewSurface materials (foam, water, water_surface, one per geom colour)
Metres, Z up, timeCodesPerSecond = the frame rate. pxr is imported here only, when used.
"""

from __future__ import annotations

import math
import os
import pathlib
import warnings
from typing import Callable, Optional

import mujoco
import numpy as np

INFINITE_PLANE = 20.0  # m, half extent a plane of size 0 (infinite in MuJoCo) is written with
PLANE_THICKNESS = 1e-3  # m, half thickness of the box a plane is written as, below its surface
VISIBLE_GROUPS = (0, 1, 2)  # geom groups MuJoCo's viewer shows by default; others become guides
WATER_RGB = (0.22, 0.48, 0.90)
WATER_MODES = ("points", "surface", "both")
DEFAULT_GEOM_RGBA = (0.5, 0.5, 0.5, 1.0)  # MuJoCo's: a geom with it and a material shows the material's
SUFFIXES = (".usda", ".usdc", ".usd")


def require_pxr():
  """The pxr modules, or an ImportError that says how to get them."""
  try:
    from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdShade, Vt  # pylint: disable=import-outside-toplevel
  except ImportError as e:
    raise ImportError(
      "USD export needs Pixar's usd-core (the pxr package): pip install mjsponge[usd] "
      f"(or pip install usd-core); importing it failed: {e}"
    ) from e
  return Gf, Sdf, Tf, Usd, UsdGeom, UsdShade, Vt


class _Names:
  """Valid, unique USD prim names under one parent."""

  def __init__(self, Tf):
    self._tf, self._used = Tf, set()

  def __call__(self, name: str) -> str:
    base = self._tf.MakeValidIdentifier(name)
    out, k = base, 1
    while out in self._used:
      out, k = f"{base}_{k}", k + 1
    self._used.add(out)
    return out


def _row(arr, world: int) -> np.ndarray:
  """One world's rows of a MuJoCo Warp or mjsponge (nworld, ...) warp array, on the host."""
  return np.array(arr[world].numpy())


def _geom_rgba(mjm, g: int) -> np.ndarray:
  rgba = np.asarray(mjm.geom_rgba[g], dtype=np.float64)
  mat = int(mjm.geom_matid[g])
  if mat >= 0 and np.allclose(rgba, DEFAULT_GEOM_RGBA):
    rgba = np.asarray(mjm.mat_rgba[mat], dtype=np.float64)
  return rgba


class UsdRecorder:
  """Writes one world of a Simulation into a USD stage, one time sample per `record()`.

  Usage: step the simulation your own way and call `record()` at every frame (the first call
  records the state as it is), then `save()`. `export_usd` does both for a span of time.

  Args:
    sim: the Simulation.
    path: the file, .usda (text), .usdc or .usd (binary crate).
    world: the world written.
    fps: frames per simulated second: the stage's timeCodesPerSecond, so that it plays in real
      time when record() is called every 1/fps simulated seconds.
    hide_absorbed: give the water inside a sponge's deformed surface width 0 (it is part of the
      sponge's look, and those near its faces would poke through it).
    bodies, cameras: write the MuJoCo bodies' geoms and the MJCF cameras.
    water: "points" (each particle, UsdGeom.Points per block), "surface" (the reconstructed free
      surface, one UsdGeom.Mesh; needs pysplashsurf) or "both".
    surface: options for `mjsponge.render.surface.reconstruct_surface` (iso, cell,
      smoothing_iters, decimate); spacing and support are the fluid's.

  Attributes: frames (samples recorded), stage (the Usd.Stage), paths ({"sponges"|"water"|
  "bodies"|"cameras": {mjsponge or MuJoCo name: prim path}, "water_surface": {"water": prim path}}).
  """

  def __init__(self, sim, path, world: int = 0, fps: float = 30.0, *, hide_absorbed: bool = True,
               bodies: bool = True, cameras: bool = True, water: str = "points", surface: Optional[dict] = None):
    self._gf, self._sdf, tf, usd, self._geom, self._shade, self._vt = require_pxr()
    if water not in WATER_MODES:
      raise ValueError(f"USD export: water must be one of {', '.join(WATER_MODES)}, got {water!r}")
    self._surface_options = dict(surface or {})
    if water != "points":
      from . import surface as surface_mod  # pylint: disable=import-outside-toplevel

      surface_mod.require_splashsurf()  # before anything is built: a missing package is told at once
      unknown = set(self._surface_options) - {"iso", "cell", "smoothing_iters", "decimate"}
      if unknown:
        raise ValueError(f"USD export: unknown surface options {', '.join(sorted(unknown))}")
      self._reconstruct = surface_mod.reconstruct_surface
    self.water = water
    from ..viewer import _Absorbed, _check_world, _SpongeMesh  # pylint: disable=import-outside-toplevel

    if not fps > 0 or not math.isfinite(fps):
      raise ValueError(f"fps must be a positive number, got {fps}")
    self.path = pathlib.Path(path)
    if self.path.suffix.lower() not in SUFFIXES:
      raise ValueError(f"USD export: '{path}' should end in one of {', '.join(SUFFIXES)}")
    self.sim = sim
    self.world = _check_world(sim, world)
    self.fps = float(fps)
    self.frames = 0
    # built in memory and exported by save(): Stage.CreateNew refuses a path whose layer is still
    # open in this process (a stage of an earlier export of the same file, say)
    self.stage = stage = usd.Stage.CreateInMemory(self.path.name)
    UsdGeom = self._geom
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(self.fps)
    stage.SetFramesPerSecond(self.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(0)
    root = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    stage.SetDefaultPrim(root)
    layer = stage.GetRootLayer()
    layer.documentation = f"mjsponge export of {getattr(sim, 'source', 'a simulation')}, world {self.world}"
    self._names = lambda: _Names(tf)
    self.paths = {"sponges": {}, "water": {}, "water_surface": {}, "bodies": {}, "cameras": {}}
    self._materials = {}
    self._looks = "/World/Looks"
    self._define_sponges(_SpongeMesh)
    self._absorbed = _Absorbed(sim, self.world) if hide_absorbed and sim.sponges and sim.fluids else None
    self._define_water()
    self._bodies = self._define_bodies() if bodies else []
    self._cameras = self._define_cameras() if cameras else []

  # --- materials ---------------------------------------------------------------------------

  def _material(self, key: str, rgb, opacity: float = 1.0, roughness: float = 0.5, ior: float = 1.5,
                from_primvar: bool = False):
    """A UsdPreviewSurface material under /World/Looks, made once per key."""
    if key in self._materials:
      return self._materials[key]
    Sdf, UsdShade = self._sdf, self._shade
    if not self._materials:
      self._geom.Scope.Define(self.stage, self._looks)
    path = f"{self._looks}/{key}"
    mat = UsdShade.Material.Define(self.stage, path)
    shader = UsdShade.Shader.Define(self.stage, f"{path}/surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    if from_primvar:
      # the colour each vertex carries (the sponge's saturation), through a primvar reader
      reader = UsdShade.Shader.Define(self.stage, f"{path}/display_color")
      reader.CreateIdAttr("UsdPrimvarReader_float3")
      reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("displayColor")
      reader.CreateInput("fallback", Sdf.ValueTypeNames.Float3).Set(self._gf.Vec3f(*map(float, rgb)))
      shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        reader.ConnectableAPI(), "result", UsdShade.AttributeType.Output, Sdf.ValueTypeNames.Float3)
    else:
      shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(self._gf.Vec3f(*map(float, rgb)))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(float(roughness))
    shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(float(opacity))
    shader.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(float(ior))
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    self._materials[key] = mat
    return mat

  def _bind(self, prim, mat):
    api = self._shade.MaterialBindingAPI.Apply(prim)
    api.Bind(mat)

  # --- sponges -----------------------------------------------------------------------------

  def _define_sponges(self, sponge_mesh):
    from ..viewer import DRY_RGB  # pylint: disable=import-outside-toplevel

    UsdGeom, Vt = self._geom, self._vt
    names = self._names()
    self._sponges = []
    if self.sim.sponges:
      UsdGeom.Scope.Define(self.stage, "/World/Sponges")
      foam = self._material("foam", DRY_RGB, roughness=0.9, from_primvar=True)
    for name, view in self.sim.sponges.items():
      m = sponge_mesh(name, view)
      path = f"/World/Sponges/{names(name)}"
      mesh = UsdGeom.Mesh.Define(self.stage, path)
      mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # the faces as they are, not smoothed
      mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)  # the lattice's surface is wound outwards
      mesh.CreateDoubleSidedAttr(False)
      mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(m.tri), 3, dtype=np.int32)))
      mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(m.tri.astype(np.int32).ravel()))
      api = UsdGeom.PrimvarsAPI(mesh)
      color = api.CreatePrimvar("displayColor", self._sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex)
      sat = api.CreatePrimvar("saturation", self._sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
      mesh.GetPrim().SetCustomDataByKey("mjsponge:sponge", name)
      self._bind(mesh.GetPrim(), foam)
      self._sponges.append((m, mesh, color, sat))
      self.paths["sponges"][name] = path

  def _record_sponges(self, t):
    from ..viewer import saturation_rgb  # pylint: disable=import-outside-toplevel

    Vt = self._vt
    for m, mesh, color, sat in self._sponges:
      x = _row(m.view.positions(backend="warp"), self.world).astype(np.float32)
      s = _row(m.view.saturation(backend="warp"), self.world)
      mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(x), t)
      mesh.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([x.min(0), x.max(0)])), t)
      rgb = saturation_rgb(m.node_saturation(s)).astype(np.float32)
      color.Set(Vt.Vec3fArray.FromNumpy(rgb), t)
      sat.Set(Vt.FloatArray.FromNumpy(np.clip(np.nan_to_num(s), 0.0, 1.0).astype(np.float32)), t)

  # --- water -------------------------------------------------------------------------------

  def _define_water(self):
    UsdGeom, Vt = self._geom, self._vt
    names = self._names()
    self._water = []
    self._water_surface = None
    fm = self.sim.water_model
    if fm is None or not self.sim.fluids:
      return
    p = fm.params
    self._domain = (np.asarray(p.lo, dtype=np.float32), np.asarray(p.hi, dtype=np.float32))
    self._spacing = float(fm.spacing)
    self._support = float(p.h)
    if self.water in ("points", "both"):
      UsdGeom.Scope.Define(self.stage, "/World/Water")
      water = self._material("water", WATER_RGB, opacity=0.5, roughness=0.05, ior=1.33)
      for name, view in self.sim.fluids.items():
        path = f"/World/Water/{names(name)}"
        pts = UsdGeom.Points.Define(self.stage, path)
        pts.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        pts.CreateWidthsAttr()
        pts.CreateIdsAttr(Vt.Int64Array.FromNumpy(np.arange(view.count, dtype=np.int64)))
        api = UsdGeom.PrimvarsAPI(pts)
        api.CreatePrimvar("displayColor", self._sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.constant).Set(
          Vt.Vec3fArray.FromNumpy(np.asarray([WATER_RGB], dtype=np.float32)))
        pts.GetPrim().SetCustomDataByKey("mjsponge:fluid", name)
        self._bind(pts.GetPrim(), water)
        self._water.append((view, pts))
        self.paths["water"][name] = path
    if self.water in ("surface", "both"):
      # one mesh for all blocks: they are one liquid (one material), and where their particles
      # mix, surfaces of their own would cross inside the water and refract twice
      UsdGeom.Scope.Define(self.stage, "/World/WaterSurface")
      path = "/World/WaterSurface/water"
      mesh = UsdGeom.Mesh.Define(self.stage, path)
      mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # already smoothed; normals written
      mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)  # splashsurf winds it outwards
      mesh.CreateDoubleSidedAttr(False)
      mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
      api = UsdGeom.PrimvarsAPI(mesh)
      api.CreatePrimvar("displayColor", self._sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.constant).Set(
        Vt.Vec3fArray.FromNumpy(np.asarray([WATER_RGB], dtype=np.float32)))
      mesh.GetPrim().SetCustomDataByKey("mjsponge:fluids", ",".join(self.sim.fluids))
      # clear and refractive: a closed surface, unlike the points, can be rendered as a volume of water
      self._bind(mesh.GetPrim(), self._material("water_surface", WATER_RGB, opacity=0.1, roughness=0.02, ior=1.33))
      self._water_surface = mesh
      self.paths["water_surface"]["water"] = path

  def _shown_water(self):
    """[(name, x (n, 3) float32 positions, shown (n,) bool)] per block (sim.fluids' order): the
    particles drawn this frame."""
    outside = self._absorbed.outside_mask() if self._absorbed is not None else None
    lo, hi = self._domain
    out = []
    for name, view in self.sim.fluids.items():
      x = _row(view.positions(backend="warp"), self.world).astype(np.float32)
      shown = np.isfinite(x).all(axis=1)
      shown &= (x >= lo).all(axis=1) & (x <= hi).all(axis=1)
      if outside is not None:
        shown &= outside[view.block.start : view.block.stop]
      out.append((name, x, shown))
    return out

  def _record_water(self, t):
    if self.sim.water_model is None or not self.sim.fluids:
      return
    blocks = self._shown_water()
    for (_, x, shown), (_, pts) in zip(blocks, self._water):
      self._record_points(pts, x, shown, t)
    if self._water_surface is not None:
      x = np.concatenate([x[shown] for _, x, shown in blocks])
      v, tri, n = self._reconstruct(x, self._spacing, self._support, normals=True, **self._surface_options)
      self._record_surface(v, tri, n, t)

  def _record_points(self, pts, x, shown, t):
    Vt = self._vt
    lo, hi = self._domain
    # hidden ones keep their slot (fixed count, stable ids) at a finite place, at width 0
    x = np.where(shown[:, None], x, np.clip(np.nan_to_num(x), lo, hi))
    w = np.where(shown, self._spacing, 0.0).astype(np.float32)
    pts.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(x), t)
    pts.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(w), t)
    if shown.any():
      r = 0.5 * self._spacing
      ext = np.stack([x[shown].min(0) - r, x[shown].max(0) + r])
    else:
      ext = np.stack([x.min(0), x.max(0)]) if len(x) else np.zeros((2, 3), np.float32)
    pts.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(ext.astype(np.float32)), t)

  def _record_surface(self, v, tri, n, t):
    Vt, mesh = self._vt, self._water_surface
    # every attribute at every sample, an empty frame too: a renderer holds a missing sample's
    # neighbour, which would pair one frame's indices with another's points
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(v), t)
    mesh.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(n), t)
    mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(tri), 3, dtype=np.int32)), t)
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(tri.ravel()), t)
    ext = np.stack([v.min(0), v.max(0)]) if len(v) else np.zeros((2, 3), np.float32)
    mesh.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(ext.astype(np.float32)), t)

  # --- bodies ------------------------------------------------------------------------------

  def _xform_ops(self, prim, scale: bool = False):
    UsdGeom = self._geom
    xf = UsdGeom.Xformable(prim)
    ops = [xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble), xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)]
    if scale:
      ops.append(xf.AddScaleOp(UsdGeom.XformOp.PrecisionDouble))
    return ops

  def _quat(self, q):
    return self._gf.Quatd(float(q[0]), self._gf.Vec3d(float(q[1]), float(q[2]), float(q[3])))

  def _vec(self, v):
    return self._gf.Vec3d(*(float(a) for a in v))

  def _define_geom(self, parent: str, names, g: int, skipped: list):
    mjm = self.sim.mj_model
    UsdGeom, Vt = self._geom, self._vt
    gtype = int(mjm.geom_type[g])
    size = np.asarray(mjm.geom_size[g], dtype=np.float64)
    name = mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom_{g}"
    path = f"{parent}/{names(name)}"
    T = mujoco.mjtGeom
    pos, quat, scale = np.asarray(mjm.geom_pos[g], dtype=np.float64), np.asarray(mjm.geom_quat[g], dtype=np.float64), None
    if gtype == T.mjGEOM_BOX:
      prim = UsdGeom.Cube.Define(self.stage, path)
      prim.CreateSizeAttr(2.0)
      scale = size
    elif gtype == T.mjGEOM_PLANE:
      prim = UsdGeom.Cube.Define(self.stage, path)
      prim.CreateSizeAttr(2.0)
      # MuJoCo's plane is its local z = 0 surface, solid below; size 0 means infinite
      half = [size[i] if size[i] > 0 else INFINITE_PLANE for i in (0, 1)]
      scale = np.array([half[0], half[1], PLANE_THICKNESS])
      rot = np.zeros(9)
      mujoco.mju_quat2Mat(rot, quat)
      pos = pos - PLANE_THICKNESS * rot.reshape(3, 3)[:, 2]
    elif gtype == T.mjGEOM_SPHERE:
      prim = UsdGeom.Sphere.Define(self.stage, path)
      prim.CreateRadiusAttr(float(size[0]))
      prim.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.array([[-1.0] * 3, [1.0] * 3], np.float32) * size[0]))
    elif gtype == T.mjGEOM_ELLIPSOID:
      prim = UsdGeom.Sphere.Define(self.stage, path)
      prim.CreateRadiusAttr(1.0)
      scale = size
    elif gtype in (T.mjGEOM_CAPSULE, T.mjGEOM_CYLINDER):
      cls = UsdGeom.Capsule if gtype == T.mjGEOM_CAPSULE else UsdGeom.Cylinder
      prim = cls.Define(self.stage, path)
      prim.CreateAxisAttr(UsdGeom.Tokens.z)
      prim.CreateRadiusAttr(float(size[0]))
      prim.CreateHeightAttr(float(2.0 * size[1]))  # a capsule's height is its spine, without the caps
      r, hz = size[0], size[1] + (size[0] if gtype == T.mjGEOM_CAPSULE else 0.0)
      prim.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.array([[-r, -r, -hz], [r, r, hz]], np.float32)))
    elif gtype == T.mjGEOM_MESH:
      m = int(mjm.geom_dataid[g])
      va, vn = int(mjm.mesh_vertadr[m]), int(mjm.mesh_vertnum[m])
      fa, fn = int(mjm.mesh_faceadr[m]), int(mjm.mesh_facenum[m])
      v = np.asarray(mjm.mesh_vert[va : va + vn], dtype=np.float32)
      f = np.asarray(mjm.mesh_face[fa : fa + fn], dtype=np.int32)
      prim = UsdGeom.Mesh.Define(self.stage, path)
      prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
      prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(v))
      prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(f), 3, dtype=np.int32)))
      prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(f.ravel()))
      prim.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([v.min(0), v.max(0)])))
    else:
      skipped.append(name)
      return None
    ops = self._xform_ops(prim.GetPrim(), scale is not None)
    ops[0].Set(self._vec(pos))
    ops[1].Set(self._quat(quat))
    if scale is not None:
      ops[2].Set(self._vec(scale))
    rgba = _geom_rgba(mjm, g)
    prim.CreateDisplayColorAttr(self._vt.Vec3fArray([self._gf.Vec3f(*map(float, rgba[:3]))]))
    prim.CreateDisplayOpacityAttr(self._vt.FloatArray([float(rgba[3])]))
    key = "geom_" + "_".join(f"{int(round(c * 255)):02x}" for c in rgba)
    self._bind(prim.GetPrim(), self._material(key, rgba[:3], opacity=rgba[3]))
    if rgba[3] <= 0:
      prim.CreateVisibilityAttr(UsdGeom.Tokens.invisible)
    elif int(mjm.geom_group[g]) not in VISIBLE_GROUPS:
      prim.CreatePurposeAttr(UsdGeom.Tokens.guide)  # collision-only groups: hidden unless asked for
    prim.GetPrim().SetCustomDataByKey("mujoco:geom", g)
    return path

  def _define_bodies(self) -> list:
    mjm = self.sim.mj_model
    UsdGeom = self._geom
    if mjm.ngeom == 0:
      return []
    UsdGeom.Scope.Define(self.stage, "/World/Bodies")
    names = self._names()
    out, skipped = [], []
    for b in range(mjm.nbody):
      geoms = [g for g in range(mjm.ngeom) if int(mjm.geom_bodyid[g]) == b]
      if not geoms:
        continue
      name = "world" if b == 0 else mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_BODY, b) or f"body_{b}"
      path = f"/World/Bodies/{names(name)}"
      xf = UsdGeom.Xform.Define(self.stage, path)
      xf.GetPrim().SetCustomDataByKey("mujoco:body", b)
      gnames = self._names()
      for g in geoms:
        self._define_geom(path, gnames, g, skipped)
      self.paths["bodies"][name] = path
      if b == 0:
        continue  # the world body stays at the origin
      out.append((b, self._xform_ops(xf.GetPrim())))
    if skipped:
      warnings.warn(f"USD export: geoms {', '.join(skipped)} are of a type not exported (height fields, SDFs)", stacklevel=3)
    return out

  def _record_bodies(self, t):
    if not self._bodies:
      return
    d = self.sim.data
    xpos, xquat = _row(d.xpos, self.world), _row(d.xquat, self.world)
    for b, (tr, orient) in self._bodies:
      tr.Set(self._vec(xpos[b]), t)
      orient.Set(self._quat(xquat[b]), t)

  # --- cameras -----------------------------------------------------------------------------

  def _define_cameras(self) -> list:
    mjm = self.sim.mj_model
    UsdGeom, Gf = self._geom, self._gf
    if mjm.ncam == 0:
      return []
    UsdGeom.Scope.Define(self.stage, "/World/Cameras")
    names = self._names()
    out = []
    aspect = mjm.vis.global_.offwidth / max(1, mjm.vis.global_.offheight)
    for c in range(mjm.ncam):
      name = mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_CAMERA, c) or f"camera_{c}"
      path = f"/World/Cameras/{names(name)}"
      cam = UsdGeom.Camera.Define(self.stage, path)
      # USD's lens in tenths of a scene unit: only the ratio of aperture to focal length counts
      focal = 50.0
      vap = 2.0 * focal * math.tan(0.5 * math.radians(float(mjm.cam_fovy[c])))
      cam.CreateFocalLengthAttr(focal)
      cam.CreateVerticalApertureAttr(vap)
      cam.CreateHorizontalApertureAttr(vap * aspect)
      cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 100.0))
      out.append((c, self._xform_ops(cam.GetPrim())))
      self.paths["cameras"][name] = path
    return out

  def _record_cameras(self, t):
    if not self._cameras:
      return
    mjm, d = self.sim.mj_model, self.sim.data
    xpos, xquat = _row(d.xpos, self.world).astype(np.float64), _row(d.xquat, self.world).astype(np.float64)
    cam_pos, cam_mat = _row(d.cam_xpos, self.world), _row(d.cam_xmat, self.world)
    for c, (tr, orient) in self._cameras:
      q = np.zeros(4)
      mat = np.asarray(cam_mat[c], dtype=np.float64).ravel()
      if int(mjm.cam_mode[c]) == mujoco.mjtCamLight.mjCAMLIGHT_FIXED or not mat.any():
        # its body's pose times its own: MuJoCo Warp fills cam_xpos/cam_xmat only from the
        # first step on, and a fixed camera needs nothing else
        b = int(mjm.cam_bodyid[c])
        p = np.zeros(3)
        mujoco.mju_rotVecQuat(p, np.asarray(mjm.cam_pos[c], dtype=np.float64), xquat[b])
        p += xpos[b]
        mujoco.mju_mulQuat(q, xquat[b], np.asarray(mjm.cam_quat[c], dtype=np.float64))
      else:  # a tracking camera: where MuJoCo Warp put it
        p = np.asarray(cam_pos[c], dtype=np.float64)
        mujoco.mju_mat2Quat(q, mat)
      tr.Set(self._vec(p), t)
      orient.Set(self._quat(q), t)

  # --- frames ------------------------------------------------------------------------------

  def record(self) -> int:
    """Writes the simulation's current state as the next frame; returns its time code."""
    t = float(self.frames)
    self._record_sponges(t)
    self._record_water(t)
    self._record_bodies(t)
    self._record_cameras(t)
    self.stage.SetEndTimeCode(t)
    self.frames += 1
    return int(t)

  def save(self) -> str:
    """Writes the file; returns its path."""
    if self.frames == 0:
      warnings.warn(f"USD export: {self.path} has no frame recorded", stacklevel=2)
    os.makedirs(self.path.parent, exist_ok=True)
    if not self.stage.GetRootLayer().Export(str(self.path)):
      raise RuntimeError(f"USD export: could not write {self.path}")
    opened = self._sdf.Layer.Find(str(self.path))
    if opened is not None:
      opened.Reload()  # a stage open on the old file now sees the new one
    return str(self.path)


def export_usd(sim, path, seconds: Optional[float] = None, fps: float = 30.0, control: Optional[Callable] = None,
               *, frames: Optional[int] = None, world: int = 0, progress: bool = True,
               on_frame: Optional[Callable] = None, **options) -> str:
  """Simulates `sim` and writes one world of it to a USD file; returns the path.

  Frames are taken as `mjsponge.render.video.write_video` takes them: frame 0 is the current
  state, each further one follows `frame_steps(timestep, fps)` MuJoCo steps, and the stage's
  timeCodesPerSecond is the rate that makes it play in real time. Give `seconds` of simulated
  time (round(seconds * fps) frames) or `frames`.

  Args:
    control: called as control(sim) before every MuJoCo step (as in write_video).
    on_frame: called as on_frame(sim, k) after frame k is recorded.
    **options: for `UsdRecorder` (hide_absorbed, bodies, cameras, water, surface).
  """
  from tqdm import tqdm  # pylint: disable=import-outside-toplevel

  from .video import frame_plan  # pylint: disable=import-outside-toplevel

  frames, steps, rate = frame_plan(sim.timestep, fps, seconds, frames)
  rec = UsdRecorder(sim, path, world=world, fps=rate, **options)
  with tqdm(total=int(frames), unit="frame", desc="exporting", disable=not progress, dynamic_ncols=True) as bar:
    for k in range(int(frames)):
      if k:
        if control is None:
          sim.step(steps)
        else:
          for _ in range(steps):
            control(sim)
            sim.step(1)
      rec.record()
      if on_frame is not None:
        on_frame(sim, k)
      bar.update(1)
  sim.check()
  return rec.save()
