"""Robot models in models/robots/: the gripper, the gantry, the Panda-like arm and the wring rig.

Most checks run plain MuJoCo on the host model that mjsponge compiles (`sim.mj_model`, the mjsponge
plugins removed): kinematics against the published Franka Panda DH table and limits, the home
keyframes holding, the gripper's force limit and symmetry, the cameras framing the task. Two checks
run the sponge physics on the CPU: the gantry's sponge resting on the table and the wring rig's
grippers holding their sponge by friction once its support is lowered.
"""

import functools
import math
import pathlib
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

import mjsponge

ROBOTS = pathlib.Path(__file__).resolve().parents[1] / "models" / "robots"
GRIPPER = ROBOTS / "gripper.xml"
SCENES = ["gantry_gripper.xml", "panda_gripper.xml", "wring_rig.xml", "squeeze.xml", "wipe.xml"]
# the grippers' TCP sites in each scene
TCPS = {
  "gantry_gripper.xml": ["gripper/grip_site"],
  "panda_gripper.xml": ["gripper/grip_site"],
  "wring_rig.xml": ["west/grip_site", "east/grip_site"],
  "squeeze.xml": ["gripper/grip_site"],
  "wipe.xml": ["gripper/grip_site"],
}
# scenes whose "home" is not qpos0 (the grasp-ready or grasped pose; qpos0 is before it)
HOME_AWAY = {"wring_rig.xml", "squeeze.xml", "wipe.xml"}

# Franka Emika Panda, published modified (Craig) DH table: (a, d, alpha) of joints 1..7; flange d = 0.107
PANDA_DH = [
  (0.0, 0.333, 0.0),
  (0.0, 0.0, -math.pi / 2),
  (0.0, 0.316, math.pi / 2),
  (0.0825, 0.0, math.pi / 2),
  (-0.0825, 0.384, -math.pi / 2),
  (0.0, 0.0, math.pi / 2),
  (0.088, 0.0, math.pi / 2),
]
PANDA_FLANGE = 0.107
PANDA_LIMITS = [
  (-2.8973, 2.8973),
  (-1.7628, 1.7628),
  (-2.8973, 2.8973),
  (-3.0718, -0.0698),
  (-2.8973, 2.8973),
  (-0.0175, 3.7525),
  (-2.8973, 2.8973),
]
PANDA_TORQUE = [87, 87, 87, 87, 12, 12, 12]
# link masses identified by Gaz et al., IEEE RA-L 2019
PANDA_MASS = [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522]
READY = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]

HAND_MASS = 0.73  # kg, Franka Hand
GRIP_FORCE = 70.0  # N, Franka Hand continuous force
STROKE = 0.04  # m per finger


@functools.lru_cache(maxsize=None)
def _sim(name: str):
  """mjsponge's CPU simulation of a scene (cached: only its host model is read, or it is stepped once)."""
  return mjsponge.load(ROBOTS / name, device="cpu")


def _host(name: str) -> mujoco.MjModel:
  return _sim(name).mj_model


def _home(m: mujoco.MjModel) -> mujoco.MjData:
  d = mujoco.MjData(m)
  mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
  mujoco.mj_forward(m, d)
  return d


def _sponge_size(name: str) -> np.ndarray:
  """Half extents of the sponge block, read from the scene's XML."""
  for body in ET.parse(ROBOTS / name).iter("body"):
    plugin = body.find("plugin")
    if plugin is not None and plugin.get("plugin") == "mjsponge.sponge":
      cfg = {c.get("key"): c.get("value") for c in plugin.iter("config")}
      return np.array([float(v) for v in cfg["size"].split()])
  raise AssertionError(f"{name} has no sponge")


def _dh_flange(q) -> np.ndarray:
  """4x4 pose of the Panda flange in the base frame, from the DH table (independent of the MJCF)."""

  def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

  def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

  def trans(x, z):
    t = np.eye(4)
    t[0, 3], t[2, 3] = x, z
    return t

  pose = np.eye(4)
  for (a, d, alpha), qi in zip(PANDA_DH, q):
    pose = pose @ rot_x(alpha) @ trans(a, 0) @ rot_z(qi) @ trans(0, d)
  return pose @ trans(0, PANDA_FLANGE)


def _site_in_base(m, d, site: str, base: str = "base") -> np.ndarray:
  b, s = d.site(base), d.site(site)
  rb = b.xmat.reshape(3, 3)
  pose = np.eye(4)
  pose[:3, :3] = rb.T @ s.xmat.reshape(3, 3)
  pose[:3, 3] = rb.T @ (s.xpos - b.xpos)
  return pose


# -- every file ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["gripper.xml", *SCENES])
def test_compiles_in_plain_mujoco(name):
  m = mujoco.MjModel.from_xml_path(str(ROBOTS / name))  # the mjsponge plugins are registered on import
  assert m.opt.timestep == 0.002
  # the sponge and the water blocks, inert in plain MuJoCo
  blocks = sum(1 for b in ET.parse(ROBOTS / name).iter("body") if b.find("plugin") is not None)
  assert m.nplugin == blocks and (blocks == 0) == (name == "gripper.xml")
  host = _host(name)  # mjsponge.load resolves <model file="gripper.xml"> next to the scene, too
  assert host.nplugin == 0 and host.nq == m.nq and host.nu == m.nu and host.nsensor == m.nsensor
  # one gripper per TCP, each with its own actuator, force/torque sensors and pads
  tcps = TCPS.get(name, ["grip_site"])
  for tcp in tcps:
    prefix = tcp[: -len("grip_site")]
    m.site(prefix + "wrist"), m.actuator(prefix + "grip")
    assert m.sensor(prefix + "wrist_force").type == mujoco.mjtSensor.mjSENS_FORCE
    assert m.sensor(prefix + "wrist_torque").type == mujoco.mjtSensor.mjSENS_TORQUE
    for pad in ("left_pad", "right_pad"):
      g = m.geom(prefix + pad)
      # sponges and water collide with geoms that would collide with contype = conaffinity = 1
      assert g.contype[0] & 1 and g.conaffinity[0] & 1
      assert g.friction[0] == pytest.approx(1.0) and g.condim[0] in (3, 4)
      assert g.type[0] == mujoco.mjtGeom.mjGEOM_BOX


@pytest.mark.parametrize("name", SCENES)
def test_home_keyframe_holds(name):
  m = _host(name)
  assert m.opt.timestep == 0.002
  key = m.key("home")
  assert np.all(key.ctrl >= m.actuator_ctrlrange[:, 0]) and np.all(key.ctrl <= m.actuator_ctrlrange[:, 1])
  lim = m.jnt_limited.astype(bool)
  q = key.qpos[m.jnt_qposadr]
  assert np.all(q[lim] >= m.jnt_range[lim, 0]) and np.all(q[lim] <= m.jnt_range[lim, 1])
  d = _home(m)
  assert d.ncon == 0, [(m.geom(c.geom1).name, m.geom(c.geom2).name) for c in d.contact[: d.ncon]]
  tcp0 = {s: d.site(s).xpos.copy() for s in TCPS[name]}
  for _ in range(200):
    mujoco.mj_step(m, d)
  np.testing.assert_allclose(d.qpos, key.qpos, atol=3e-3)  # m on slides, rad on hinges
  for s, p in tcp0.items():
    drift = np.linalg.norm(d.site(s).xpos - p)
    assert drift < 3e-3, f"{s} drifted {drift * 1e3:.1f} mm from home"
  assert np.abs(d.qvel).max() < 0.01


@pytest.mark.parametrize("name", SCENES)
def test_qpos0_is_a_valid_start(name):
  """mjsponge.load starts from qpos0 (it applies no keyframe): qpos0 must be a sensible pose."""
  m = _host(name)
  lim = m.jnt_limited.astype(bool)
  q = m.qpos0[m.jnt_qposadr]
  assert np.all(q[lim] >= m.jnt_range[lim, 0]) and np.all(q[lim] <= m.jnt_range[lim, 1])
  d = mujoco.MjData(m)
  mujoco.mj_forward(m, d)
  assert d.ncon == 0
  for tcp in TCPS[name]:  # every gripper starts open
    prefix = tcp[: -len("grip_site")]
    assert d.sensor(prefix + "width").data[0] == pytest.approx(2 * STROKE)
  if name not in HOME_AWAY:
    np.testing.assert_allclose(m.qpos0, m.key("home").qpos, atol=1e-7)


@pytest.mark.parametrize("name", SCENES)
def test_task_camera_frames_grippers_and_sponge(name):
  m = _host(name)
  d = _home(m)
  cam = d.camera("task")
  rot = cam.xmat.reshape(3, 3)
  tan = math.tan(math.radians(m.camera("task").fovy[0]) / 2)
  aspect = m.vis.global_.offwidth / m.vis.global_.offheight
  corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * _sponge_size(name)
  points = [d.site(s).xpos for s in TCPS[name]] + list(d.body("sponge").xpos + corners)
  for p in points:
    v = rot.T @ (p - cam.xpos)  # camera frame: x right, y up, looking along -z
    assert v[2] < 0, f"{p} is behind the camera"
    ndc = np.array([v[0] / (-v[2] * tan * aspect), v[1] / (-v[2] * tan)])
    assert np.all(np.abs(ndc) < 0.9), f"{p} projects to {ndc}, outside the image"


# -- gripper ------------------------------------------------------------------------------------------


def test_gripper_design():
  m = mujoco.MjModel.from_xml_path(str(GRIPPER))
  a = m.actuator("grip")
  assert a.trntype[0] == mujoco.mjtTrn.mjTRN_TENDON and a.trnid[0] == m.tendon("width").id
  np.testing.assert_allclose(a.forcerange, [-GRIP_FORCE, GRIP_FORCE])
  assert m.actuator_forcelimited[a.id]
  np.testing.assert_allclose(a.ctrlrange, [0, 2 * STROKE])
  for f in ("left_finger", "right_finger"):
    assert m.joint(f).type[0] == mujoco.mjtJoint.mjJNT_SLIDE
    np.testing.assert_allclose(m.joint(f).range, [0, STROKE])
    assert 0.01 <= m.body(f).mass[0] <= 0.1  # tens of grams
  assert m.body_subtreemass[m.body("hand").id] == pytest.approx(HAND_MASS, rel=0.02)
  d = mujoco.MjData(m)
  mujoco.mj_forward(m, d)
  # open: 8 cm between the pad faces, TCP 0.1034 m from the wrist along the approach axis
  lp, rp = d.geom("left_pad"), d.geom("right_pad")
  gap = np.linalg.norm(lp.xpos - rp.xpos) - m.geom("left_pad").size[1] - m.geom("right_pad").size[1]
  assert gap == pytest.approx(2 * STROKE, abs=1e-6)
  w = d.site("wrist")
  tcp_local = w.xmat.reshape(3, 3).T @ (d.site("grip_site").xpos - w.xpos)
  np.testing.assert_allclose(tcp_local, [0, 0, 0.1034], atol=1e-6)
  np.testing.assert_allclose(0.5 * (lp.xpos + rp.xpos), d.site("grip_site").xpos, atol=1e-6)
  # hanging from its mount, the wrist sensor reads the hand's weight
  assert np.linalg.norm(d.sensor("wrist_force").data) == pytest.approx(HAND_MASS * 9.81, rel=0.01)


def test_gripper_closes_symmetrically_within_its_force_limit():
  m = mujoco.MjModel.from_xml_path(str(GRIPPER))
  d = mujoco.MjData(m)
  ql, qr = m.joint("left_finger").qposadr[0], m.joint("right_finger").qposadr[0]
  assert d.qpos[ql] == d.qpos[qr] == STROKE  # qpos0: open
  d.ctrl[:] = 0.0
  closed_at = None
  for _ in range(200):
    mujoco.mj_step(m, d)
    assert abs(d.qpos[ql] - d.qpos[qr]) < 1e-4
    assert abs(d.actuator_force[0]) <= GRIP_FORCE + 1e-9
    if closed_at is None and d.qpos[ql] + d.qpos[qr] < 0.002:
      closed_at = d.time
  assert closed_at is not None and 0.1 < closed_at < 0.3, closed_at
  assert d.qpos[ql] < 1e-3 and d.qpos[qr] < 1e-3
  d.ctrl[:] = 2 * STROKE
  for _ in range(200):
    mujoco.mj_step(m, d)
  np.testing.assert_allclose(d.qpos[[ql, qr]], STROKE, atol=1e-3)


def test_gripper_squeezes_a_block_with_its_force_limit():
  spec = mujoco.MjSpec.from_file(str(GRIPPER))
  spec.option.gravity = [0, 0, 0]
  block = spec.worldbody.add_body(name="block", pos=[0, 0, 0.3 - 0.1034])  # at the TCP
  block.add_freejoint()
  block.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.025, 0.02], mass=0.1)
  m = spec.compile()
  d = mujoco.MjData(m)
  d.ctrl[:] = 0.0  # close on the 5 cm block
  for _ in range(250):
    mujoco.mj_step(m, d)
  squeeze = {}
  for i, c in enumerate(d.contact[: d.ncon]):
    names = {m.geom(c.geom1).name, m.geom(c.geom2).name}
    pad = (names & {"left_pad", "right_pad"}).pop() if names & {"left_pad", "right_pad"} else None
    if pad and "block" in {m.body(m.geom_bodyid[g]).name for g in (c.geom1, c.geom2)}:
      f = np.zeros(6)
      mujoco.mj_contactForce(m, d, i, f)
      squeeze[pad] = squeeze.get(pad, 0.0) + f[0]
  assert set(squeeze) == {"left_pad", "right_pad"}
  for pad, f in squeeze.items():
    assert f == pytest.approx(GRIP_FORCE, rel=0.05), f"{pad} squeezes with {f:.1f} N"
  # the pads stop at the block (MuJoCo contacts are soft: about 1 mm into each face at 70 N)
  assert d.sensor("width").data[0] == pytest.approx(0.05, abs=3e-3)


def test_gantry_wrist_sensor_carries_the_hand():
  m = _host("gantry_gripper.xml")
  d = _home(m)
  for _ in range(50):
    mujoco.mj_step(m, d)
  force = d.sensor("gripper/wrist_force").data
  assert np.linalg.norm(force) == pytest.approx(HAND_MASS * 9.81, rel=0.02)
  # the hand points down: its weight lies along the wrist frame's z axis
  assert abs(force[2]) == pytest.approx(np.linalg.norm(force), rel=1e-3)
  assert np.linalg.norm(d.sensor("gripper/wrist_torque").data) < 1e-3


# -- Panda --------------------------------------------------------------------------------------------


def test_panda_joints_limits_and_masses():
  m = _host("panda_gripper.xml")
  hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
  assert len(hinges) == 7
  assert [m.joint(j).name for j in hinges] == [f"joint{i}" for i in range(1, 8)]
  np.testing.assert_allclose(m.jnt_range[hinges], PANDA_LIMITS, atol=1e-9)
  assert all(m.jnt_limited[hinges])
  for i, (mass, torque) in enumerate(zip(PANDA_MASS, PANDA_TORQUE), start=1):
    assert m.body(f"link{i}").mass[0] == pytest.approx(mass, rel=0.1)
    a = m.actuator(f"joint{i}")
    assert a.trnid[0] == m.joint(f"joint{i}").id and a.gainprm[0] > 0
    np.testing.assert_allclose(a.forcerange, [-torque, torque])
    np.testing.assert_allclose(a.ctrlrange, PANDA_LIMITS[i - 1])
    np.testing.assert_allclose(m.jnt_actfrcrange[m.joint(f"joint{i}").id], [-torque, torque])
    assert m.joint(f"joint{i}").armature[0] > 0


def test_panda_forward_kinematics_matches_the_dh_table():
  m = _host("panda_gripper.xml")
  d = mujoco.MjData(m)
  d.qpos[:7] = 0.0  # the DH zero (joint 4 outside its range is fine for kinematics)
  mujoco.mj_kinematics(m, d)
  flange = _site_in_base(m, d, "flange")
  np.testing.assert_allclose(flange[:3, 3], [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107], atol=1e-3)
  np.testing.assert_allclose(flange[:3, 2], [0, 0, -1], atol=1e-6)  # pointing down
  rng = np.random.default_rng(0)
  lo, hi = np.array(PANDA_LIMITS).T
  for q in [np.zeros(7), np.array(READY), *rng.uniform(lo, hi, size=(5, 7))]:
    d.qpos[:7] = q
    mujoco.mj_kinematics(m, d)
    mj, dh = _site_in_base(m, d, "flange"), _dh_flange(q)
    np.testing.assert_allclose(mj[:3, 3], dh[:3, 3], atol=1e-5)
    np.testing.assert_allclose(mj[:3, :3], dh[:3, :3], atol=1e-5)
  # the hand: TCP 0.1034 m beyond the flange, turned by -pi/4 about its axis
  d.qpos[:7] = READY
  mujoco.mj_kinematics(m, d)
  f, tcp = _site_in_base(m, d, "flange"), _site_in_base(m, d, "gripper/grip_site")
  np.testing.assert_allclose(f[:3, :3].T @ (tcp[:3, 3] - f[:3, 3]), [0, 0, 0.1034], atol=1e-6)
  rz = f[:3, :3].T @ tcp[:3, :3]
  assert math.atan2(rz[1, 0], rz[0, 0]) == pytest.approx(-math.pi / 4, abs=1e-6)


def test_panda_home_is_the_ready_pose_over_the_sponge():
  m = _host("panda_gripper.xml")
  d = _home(m)
  np.testing.assert_allclose(d.qpos[:7], READY, atol=1e-4)
  np.testing.assert_allclose(d.qpos[7:9], STROKE)
  tcp, sponge = d.site("gripper/grip_site").xpos, d.body("sponge").xpos
  np.testing.assert_allclose(tcp[:2], sponge[:2], atol=0.01)
  table = d.geom("table_top").xpos[2] + m.geom("table_top").size[2]
  assert 0.3 < tcp[2] - table < 0.6
  # the fingers slide along world y, across the sponge's 6 cm
  lp, rp = d.geom("gripper/left_pad").xpos, d.geom("gripper/right_pad").xpos
  axis = (lp - rp) / np.linalg.norm(lp - rp)
  assert abs(axis[1]) == pytest.approx(1.0, abs=1e-4)


# -- with the sponge physics (CPU) --------------------------------------------------------------------


def test_panda_kinematics_agree_in_mujoco_warp():
  sim = _sim("panda_gripper.xml")
  m = sim.mj_model
  sim.data.ctrl.assign(m.key("home").ctrl[None].astype(np.float32))
  sim.step(1)  # the step's kinematics are those of qpos0, the ready pose
  d = mujoco.MjData(m)
  mujoco.mj_kinematics(m, d)
  np.testing.assert_allclose(sim.data.site_xpos.numpy()[0], d.site_xpos, atol=2e-5)
  flange = _site_in_base(m, d, "flange")
  np.testing.assert_allclose(flange, _dh_flange(READY), atol=1e-5)


def test_gantry_sponge_rests_on_the_table():
  sim = _sim("gantry_gripper.xml")
  m = sim.mj_model
  ctrl = m.key("home").ctrl[None].astype(np.float32)
  sim.data.ctrl.assign(ctrl)  # mjsponge.load starts at qpos0 (= home here) with ctrl = 0
  table = m.geom_pos[m.geom("table_top").id][2] + m.body_pos[m.body("table").id][2] + m.geom("table_top").size[2]
  sim.step(50)
  assert sim.time == pytest.approx(50 * 0.002, rel=1e-4)
  p = sim.sponges["sponge"].positions()
  qpos = sim.data.qpos.numpy()
  assert np.isfinite(p).all() and np.isfinite(qpos).all()
  assert abs(p[0, :, 2].min() - table) < 2e-3
  np.testing.assert_allclose(qpos[0], m.key("home").qpos, atol=2e-3)  # the gripper waits open above it


def test_wring_rig_holds_the_sponge_by_friction():
  sim = _sim("wring_rig.xml")
  m = sim.mj_model
  ctrl = np.zeros((1, m.nu), np.float32)
  ctrl[0, m.actuator("west/grip").id] = ctrl[0, m.actuator("east/grip").id] = 0.022
  sim.data.ctrl.assign(ctrl)  # close both grippers on the sponge's ends
  sim.step(60)
  view = sim.sponges["sponge"]
  ends = np.abs(view.rest_positions()[0][:, 0]) > 0.045  # under the pads (x = 0.034 .. 0.056)
  z0 = view.positions()[0][ends, 2].mean()
  ctrl[0, m.actuator("rest").id] = -0.05  # take the support away
  sim.data.ctrl.assign(ctrl)
  sim.step(60)
  p = view.positions()[0]
  qpos = sim.data.qpos.numpy()[0]
  assert np.isfinite(p).all() and np.isfinite(qpos).all()
  assert qpos[m.joint("rest").qposadr[0]] < -0.04
  # free fall would have taken it down by centimetres; the pads hold its ends within a millimetre
  # (the wet sponge's middle sags between them under its 0.11 kg)
  assert abs(p[ends, 2].mean() - z0) < 1e-3
  top = m.body_pos[m.body("rest").id][2] + qpos[m.joint("rest").qposadr[0]] + m.geom("rest_top").size[2]
  assert p[:, 2].min() > top + 0.02
