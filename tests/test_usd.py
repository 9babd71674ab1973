"""USD export (mjsponge.render.usd, `mjsponge export`): what the stage holds at each time sample
against the simulation at that frame, and the message when usd-core is missing."""

import os
import subprocess
import sys

import mujoco
import mujoco_warp as mjw
import numpy as np
import pytest

import mjsponge
from mjsponge import cli
from mjsponge.render import usd
from mjsponge.render.video import frame_steps

pxr = pytest.importorskip("pxr")
from pxr import Gf, Usd, UsdGeom  # noqa: E402  pylint: disable=wrong-import-position

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
WORLD = 1  # not world 0, so that a mix-up of worlds shows
FPS = 250.0  # 2 steps of 2 ms per frame: a few frames are cheap on a CPU
FRAMES = 4


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
  """A short wet clip exported, with what the simulation held at each frame."""
  sim = mjsponge.load(os.path.join(MODELS, "ball_on_wet_sponge.xml"), nworld=2, device="cpu")
  # world 1 made unlike world 0: its sponge (with its water) 1 mm higher, its ball 5 mm aside
  lift = np.array([0.0, 0.0, 1e-3], dtype=np.float32)
  for view in (sim.sponges["sponge"], sim.fluids["sponge:pores"]):
    x = view.positions()
    x[WORLD] += lift
    view.set_positions(x)
  qpos = sim.data.qpos.numpy()
  qpos[WORLD, sim.mj_model.jnt_qposadr[0]] += 5e-3
  sim.data.qpos.assign(qpos)
  mjw.kinematics(sim.model, sim.data)
  path = tmp_path_factory.mktemp("usd") / "clip.usda"
  frames = []

  def on_frame(s, k):
    d = s.data
    frames.append({
      "k": k,
      "sponge": s.sponges["sponge"].positions()[WORLD],
      "fluids": {name: v.positions()[WORLD] for name, v in s.fluids.items()},
      "xpos": d.xpos.numpy()[WORLD].copy(),
      "xquat": d.xquat.numpy()[WORLD].copy(),
      "geom_xpos": d.geom_xpos.numpy()[WORLD].copy(),
      "geom_xmat": d.geom_xmat.numpy()[WORLD].copy(),
    })

  out = usd.export_usd(sim, path, fps=FPS, frames=FRAMES, world=WORLD, progress=False, on_frame=on_frame)
  stage = Usd.Stage.Open(out)
  assert stage is not None
  return sim, stage, frames


def _id(sim, kind, name):
  return mujoco.mj_name2id(sim.mj_model, kind, name)


def test_stage_metadata(clip):
  sim, stage, frames = clip
  assert [f["k"] for f in frames] == list(range(FRAMES))
  assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
  assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
  _, rate = frame_steps(sim.timestep, FPS)
  assert stage.GetTimeCodesPerSecond() == pytest.approx(rate, rel=1e-12)
  assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, FRAMES - 1)
  assert stage.GetDefaultPrim().GetPath() == "/World"


def test_sponge_points_are_positions_at_each_frame(clip):
  sim, stage, frames = clip
  view = sim.sponges["sponge"]
  mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Sponges/sponge"))
  assert mesh
  # the viewer's surface: the lattice's outward triangles, fixed
  assert list(mesh.GetFaceVertexCountsAttr().Get()) == [3] * len(view.surface_triangles())
  np.testing.assert_array_equal(np.asarray(mesh.GetFaceVertexIndicesAttr().Get()), view.surface_triangles().ravel())
  assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
  assert mesh.GetPointsAttr().GetTimeSamples() == [float(k) for k in range(FRAMES)]
  color = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("displayColor")
  for f in frames:
    x = np.asarray(mesh.GetPointsAttr().Get(f["k"]), dtype=np.float32)
    np.testing.assert_array_equal(x, f["sponge"])
    assert len(color.Get(f["k"])) == view.count
  # it is an animation: the nodes moved between the first and last frame
  assert np.abs(frames[-1]["sponge"] - frames[0]["sponge"]).max() > 0


def test_sponge_colour_follows_saturation(clip):
  sim, stage, _ = clip
  from mjsponge.viewer import DRY_RGB, WET_RGB

  mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Sponges/sponge"))
  api = UsdGeom.PrimvarsAPI(mesh)
  s = np.asarray(api.GetPrimvar("saturation").Get(FRAMES - 1))
  np.testing.assert_allclose(s, np.clip(sim.sponges["sponge"].saturation()[WORLD], 0, 1), rtol=0, atol=1e-6)
  rgb = np.asarray(api.GetPrimvar("displayColor").Get(FRAMES - 1))
  # a saturated sponge (saturation 1 at load) is drawn near the wet colour on its surface
  surf = np.unique(sim.sponges["sponge"].surface_triangles())
  dist_wet = np.linalg.norm(rgb[surf] - WET_RGB, axis=1)
  span = np.linalg.norm(np.subtract(DRY_RGB, WET_RGB))
  assert np.median(dist_wet) < 0.25 * span


def test_particles_count_and_positions(clip):
  sim, stage, frames = clip
  spacing = sim.water_model.spacing
  for name, view in sim.fluids.items():
    prim = stage.GetPrimAtPath(f"/World/Water/{name.replace(':', '_')}")
    pts = UsdGeom.Points(prim)
    assert pts, name
    for f in frames:
      x = np.asarray(pts.GetPointsAttr().Get(f["k"]), dtype=np.float32)
      w = np.asarray(pts.GetWidthsAttr().Get(f["k"]))
      assert len(x) == len(w) == view.count, name
      shown = w > 0
      np.testing.assert_array_equal(w[shown], np.float32(spacing))
      np.testing.assert_array_equal(x[shown], f["fluids"][name][shown])
      # hidden: inside the sponge's surface (its pore water), which lies within its bounding box
      lo, hi = f["sponge"].min(0), f["sponge"].max(0)
      inside_box = ((f["fluids"][name] >= lo) & (f["fluids"][name] <= hi)).all(1)
      assert inside_box[~shown].all(), name
  # the puddle in the tray's corner is shown whole; most of the sponge's own water is inside it
  assert (np.asarray(UsdGeom.Points(stage.GetPrimAtPath("/World/Water/water")).GetWidthsAttr().Get(0)) > 0).all()
  pores = np.asarray(UsdGeom.Points(stage.GetPrimAtPath("/World/Water/sponge_pores")).GetWidthsAttr().Get(FRAMES - 1))
  assert (pores == 0).mean() > 0.5


def test_rigid_body_pose_is_mujoco_warps(clip):
  sim, stage, frames = clip
  b = _id(sim, mujoco.mjtObj.mjOBJ_BODY, "ball")
  g = _id(sim, mujoco.mjtObj.mjOBJ_GEOM, "ball")
  body = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Bodies/ball"))
  sphere = UsdGeom.Sphere(stage.GetPrimAtPath("/World/Bodies/ball/ball"))
  assert sphere.GetRadiusAttr().Get() == pytest.approx(0.03, rel=1e-7)
  for f in frames:
    m = body.ComputeLocalToWorldTransform(f["k"])
    np.testing.assert_allclose(np.asarray(m.ExtractTranslation()), f["xpos"][b], rtol=0, atol=1e-7)
    q = m.ExtractRotationQuat()
    got = np.array([q.GetReal(), *q.GetImaginary()])
    # q and -q are the same rotation
    assert min(np.abs(got - f["xquat"][b]).max(), np.abs(got + f["xquat"][b]).max()) < 1e-6
    # the geom's own frame composes to MuJoCo Warp's geom pose
    mg = sphere.ComputeLocalToWorldTransform(f["k"])
    np.testing.assert_allclose(np.asarray(mg.ExtractTranslation()), f["geom_xpos"][g], rtol=0, atol=1e-7)
  # the ball falls while the clip runs
  assert frames[-1]["xpos"][b][2] < frames[0]["xpos"][b][2]
  z = [UsdGeom.Xformable(stage.GetPrimAtPath("/World/Bodies/ball")).ComputeLocalToWorldTransform(k).ExtractTranslation()[2]
       for k in range(FRAMES)]
  assert z[-1] < z[0]


def test_boxes_and_plane_match_their_geoms(clip):
  sim, stage, frames = clip
  mjm = sim.mj_model
  f = frames[0]
  for name in ("wall_x0", "wall_y1"):
    g = _id(sim, mujoco.mjtObj.mjOBJ_GEOM, name)
    cube = UsdGeom.Cube(stage.GetPrimAtPath(f"/World/Bodies/world/{name}"))
    m = cube.ComputeLocalToWorldTransform(0)
    half = mjm.geom_size[g]
    for corner in ((1, 1, 1), (-1, 1, -1)):
      got = np.asarray(m.Transform(Gf.Vec3d(*corner)))
      want = f["geom_xpos"][g] + f["geom_xmat"][g].reshape(3, 3) @ (half * corner)
      np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * np.abs(half).max())
  # the floor: a thin box whose top face is the plane z = 0
  floor = UsdGeom.Cube(stage.GetPrimAtPath("/World/Bodies/world/floor")).ComputeLocalToWorldTransform(0)
  top = np.asarray(floor.Transform(Gf.Vec3d(1, 1, 1)))
  bottom = np.asarray(floor.Transform(Gf.Vec3d(-1, -1, -1)))
  np.testing.assert_allclose(top, [0.5, 0.5, 0.0], rtol=0, atol=1e-12)
  assert bottom[2] < 0 and bottom[2] > -0.01


def test_camera_is_exported(clip):
  sim, stage, _ = clip
  c = _id(sim, mujoco.mjtObj.mjOBJ_CAMERA, "front")
  cam = UsdGeom.Camera(stage.GetPrimAtPath("/World/Cameras/front"))
  fovy = 2 * np.degrees(np.arctan(0.5 * cam.GetVerticalApertureAttr().Get() / cam.GetFocalLengthAttr().Get()))
  assert fovy == pytest.approx(sim.mj_model.cam_fovy[c], rel=1e-5)
  # MuJoCo's camera looks along its -z, as USD's does: the view direction is the same
  m = cam.GetPrim()
  fwd = np.asarray(UsdGeom.Xformable(m).ComputeLocalToWorldTransform(0).TransformDir(Gf.Vec3d(0, 0, -1)))
  want = -sim.data.cam_xmat.numpy()[WORLD, c].reshape(3, 3)[:, 2]
  np.testing.assert_allclose(fwd, want, rtol=0, atol=1e-6)


def test_stage_passes_usd_validators(clip):
  _, stage, _ = clip
  validation = pytest.importorskip("pxr.UsdValidation")
  ctx = validation.ValidationContext(validation.ValidationRegistry().GetOrLoadAllValidators())
  errors = [e.GetMessage() for e in ctx.Validate(stage)]
  assert not errors


def test_missing_pxr_says_how_to_install(clip, monkeypatch, tmp_path, capsys):
  sim = clip[0]
  monkeypatch.setitem(sys.modules, "pxr", None)  # `from pxr import ...` raises ImportError now
  with pytest.raises(ImportError, match=r"pip install mjsponge\[usd\]"):
    usd.UsdRecorder(sim, tmp_path / "x.usda")
  assert not (tmp_path / "x.usda").exists()
  scene = os.path.join(MODELS, "ball_on_wet_sponge.xml")
  assert cli.main(["export", scene, "--out", str(tmp_path / "x.usda"), "--seconds", "0.01"]) == 2
  assert "pip install mjsponge[usd]" in capsys.readouterr().err


def test_core_imports_without_pxr():
  # pxr blocked: mjsponge, its renderer package, the export module and the CLI still import
  code = "import sys; sys.modules['pxr'] = None; import mjsponge, mjsponge.render, mjsponge.render.usd, mjsponge.cli"
  subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=300)


def test_cli_export_with_control(tmp_path):
  # the plate of squish_planes_wet is a mocap body: the control file lifts it off the sponge, every step
  control = tmp_path / "control.py"
  count = tmp_path / "count.txt"
  control.write_text(
    "import numpy as np\n"
    "def control(sim):\n"
    f"  open({str(count)!r}, 'a').write('x')\n"
    "  pos = sim.data.mocap_pos.numpy()\n"
    "  pos[:, 0, 2] = 0.05\n"
    "  sim.data.mocap_pos.assign(pos)\n"
  )
  out = tmp_path / "clip.usdc"
  args = ["export", os.path.join(MODELS, "squish_planes_wet.xml"), "--out", str(out), "--seconds", str(2 / FPS),
          "--fps", str(FPS), "--world", "1", "--control", str(control), "--device", "cpu", "--no-progress"]
  assert cli.main(args) == 0
  steps, _ = frame_steps(0.002, FPS)
  assert len(count.read_text()) == steps  # one frame after the first: control ran before each step
  stage = Usd.Stage.Open(str(out))
  plate = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Bodies/top_plate"))
  assert plate.ComputeLocalToWorldTransform(0).ExtractTranslation()[2] == pytest.approx(0.0451, rel=1e-6)
  assert plate.ComputeLocalToWorldTransform(1).ExtractTranslation()[2] == pytest.approx(0.05, rel=1e-6)
  assert len(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Sponges/sponge")).GetPointsAttr().Get(1)) > 0


SHAPES = """<mujoco model="shapes"><asset><mesh name="tet" vertex="0 0 0  0.02 0 0  0 0.03 0  0 0 0.04"/></asset>
<worldbody><geom name="ground" type="plane" size="0 0 1"/>
<body name="b" pos="0.1 0.2 0.3" euler="10 20 30"><freejoint/>
<geom name="cap" type="capsule" size="0.01 0.02" pos="0.01 0 0" euler="0 40 0"/>
<geom name="cyl" type="cylinder" size="0.015 0.025" pos="0 0.05 0" euler="30 0 0"/>
<geom name="ell" type="ellipsoid" size="0.01 0.02 0.03" pos="0 0 0.05" euler="0 0 45"/>
<geom name="msh" type="mesh" mesh="tet" pos="0.03 0.03 0"/>
<geom name="hidden" type="box" size="0.01 0.01 0.01" group="3"/>
</body></worldbody></mujoco>"""


def test_geom_shapes_land_where_mujoco_puts_them(tmp_path):
  sim = mjsponge.load(SHAPES, device="cpu")  # no sponge, no water: bodies only
  rec = usd.UsdRecorder(sim, tmp_path / "shapes.usda")
  rec.record()
  stage = Usd.Stage.Open(rec.save())
  mjm = sim.mj_model
  gx, gm = sim.data.geom_xpos.numpy()[0], sim.data.geom_xmat.numpy()[0].reshape(-1, 3, 3)

  def world(name):
    return UsdGeom.Xformable(stage.GetPrimAtPath(f"/World/Bodies/b/{name}")).ComputeLocalToWorldTransform(0)

  def at(m, p):
    return np.asarray(m.Transform(Gf.Vec3d(*map(float, p))))

  tol = 1e-5  # of a geom's size: MuJoCo Warp's float32 poses round at ~3e-8 m here
  for name, cls in (("cap", UsdGeom.Capsule), ("cyl", UsdGeom.Cylinder)):
    g = _id(sim, mujoco.mjtObj.mjOBJ_GEOM, name)
    prim = cls(stage.GetPrimAtPath(f"/World/Bodies/b/{name}"))
    r, half = mjm.geom_size[g][:2]
    assert prim.GetRadiusAttr().Get() == pytest.approx(r, rel=1e-7)
    # the spine's ends (a capsule's height leaves out its caps) along the geom's z axis
    h = prim.GetHeightAttr().Get()
    for sgn in (1, -1):
      np.testing.assert_allclose(at(world(name), (0, 0, sgn * h / 2)), gx[g] + sgn * half * gm[g][:, 2], rtol=0, atol=tol * half)
  g = _id(sim, mujoco.mjtObj.mjOBJ_GEOM, "ell")
  for axis in range(3):
    e = np.eye(3)[axis]
    np.testing.assert_allclose(at(world("ell"), e), gx[g] + mjm.geom_size[g][axis] * gm[g][:, axis], rtol=0,
                               atol=tol * mjm.geom_size[g][axis])
  # the mesh's vertices where the MJCF put them: the body's frame at (0.03, 0.03, 0), whatever
  # MuJoCo's recentring of the mesh did to its own frame
  b = _id(sim, mujoco.mjtObj.mjOBJ_BODY, "b")
  xb, rb = sim.data.xpos.numpy()[0, b], sim.data.xmat.numpy()[0, b].reshape(3, 3)
  want = xb + (np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.03, 0], [0, 0, 0.04]]) + [0.03, 0.03, 0]) @ rb.T
  mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Bodies/b/msh"))
  got = np.array([at(world("msh"), p) for p in mesh.GetPointsAttr().Get()])
  dist = np.linalg.norm(got[:, None] - want[None], axis=2)
  assert dist.min(axis=0).max() < tol * 0.04 and dist.min(axis=1).max() < tol * 0.04
  assert len(mesh.GetFaceVertexIndicesAttr().Get()) == 12
  # an infinite plane is a large box; a collision-only group is a guide (not rendered)
  ground = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Bodies/world/ground")).ComputeLocalToWorldTransform(0)
  np.testing.assert_allclose(at(ground, (1, 1, 1)), [usd.INFINITE_PLANE, usd.INFINITE_PLANE, 0], rtol=0, atol=1e-9)
  assert UsdGeom.Imageable(stage.GetPrimAtPath("/World/Bodies/b/hidden")).ComputePurpose() == UsdGeom.Tokens.guide
  assert UsdGeom.Imageable(stage.GetPrimAtPath("/World/Bodies/b/cap")).ComputePurpose() == UsdGeom.Tokens.default_
