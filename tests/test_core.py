"""The core's shape: the import graph, per-world materials, the embedded step, device views."""

import ast
import pathlib

import mujoco_warp as mjw
import numpy as np
import pytest
import warp as wp

import mjsponge
from scenes import pool_walls, sponge_body, wet

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "mjsponge"


# -- the import graph -------------------------------------------------------------------------


def _imports(path: pathlib.Path) -> set:
  """Every mjsponge module a file imports, at top level or inside functions."""
  pkg = ".".join(path.relative_to(ROOT).parent.parts)  # the package relative imports start from
  out = set()
  for node in ast.walk(ast.parse(path.read_text())):
    if isinstance(node, ast.Import):
      out |= {a.name for a in node.names if a.name.startswith("mjsponge")}
    elif isinstance(node, ast.ImportFrom):
      if node.level:
        base = pkg.split(".")
        base = base[: len(base) - (node.level - 1)]
        name = ".".join(base + ([node.module] if node.module else []))
      else:
        name = node.module or ""
      if name.startswith("mjsponge"):
        out.add(name)
        out |= {f"{name}.{a.name}" for a in node.names}
  return out


def _package_imports(sub: str) -> set:
  files = list((PKG / sub).glob("*.py"))
  assert files, sub
  return set().union(*(_imports(f) for f in files))


def _touches(imports: set, package: str) -> list:
  return sorted(i for i in imports if i == package or i.startswith(package + "."))


def test_solvers_do_not_import_each_other_or_the_couplings():
  water, sponge = _package_imports("water"), _package_imports("sponge")
  assert not _touches(water, "mjsponge.sponge"), _touches(water, "mjsponge.sponge")
  assert not _touches(water, "mjsponge.couplings"), _touches(water, "mjsponge.couplings")
  assert not _touches(sponge, "mjsponge.water"), _touches(sponge, "mjsponge.water")
  assert not _touches(sponge, "mjsponge.couplings"), _touches(sponge, "mjsponge.couplings")


def test_the_pore_coupling_imports_both_solvers():
  pores = _imports(PKG / "couplings" / "pores.py")
  assert _touches(pores, "mjsponge.water") and _touches(pores, "mjsponge.sponge")


def test_the_import_walker_sees_relative_imports_inside_functions(tmp_path):
  # the walker itself must be able to fail: a function-level relative import is found
  f = ROOT / "mjsponge" / "water" / "_probe_for_test.py"
  f.write_text("def f():\n  from ..couplings import pores\n")
  try:
    assert "mjsponge.couplings.pores" in _imports(f)
  finally:
    f.unlink()


# -- per-world materials ----------------------------------------------------------------------

# a dry sponge dipped into a pool, a ball on a slide pressing it, and a drop of water beside
SPONGE_KEYS = {"young": 60000.0, "suction": 2000.0, "porosity": 0.7, "permeability": 1e-8, "density": 60.0}
FLUID_KEYS = {"viscosity": 1e-3}


def _scene(sponge_extra=None, fluid_extra=None):
  sponge_extra = sponge_extra or {}
  fluid = "".join(f'<config key="{k}" value="{v!r}"/>' for k, v in (fluid_extra or {}).items())
  bodies = (
    sponge_body("sponge", "0 0 0.025", "0.02 0.02 0.02", iterations=3, **{k: repr(v) for k, v in sponge_extra.items()})
    + '<body name="ball" pos="0 0 0.067"><joint name="slide" type="slide" axis="0 0 1"/>'
    '<geom name="ball" type="sphere" size="0.02" density="500"/></body>'
  )
  return wet(
    geoms=pool_walls(0, 0, 0.04, 0.05, "w"), bodies=bodies, water_pos="0 0 0.01", water_size="0.04 0.04 0.01",
    domain="-0.06 -0.06 -0.01 0.06 0.06 0.14", name="per_world", fluid_extra=fluid,
    actuators='<actuator><velocity joint="slide" kv="20"/></actuator>',
  )


def _state(sim, w):
  return np.concatenate([
    sim.sponges["sponge"].positions()[w].ravel(), sim.sponges["sponge"].velocities()[w].ravel(),
    sim.fluids["water"].positions()[w].ravel(), sim.fluids["water"].velocities()[w].ravel(),
    sim.data.qpos.numpy()[w], sim.data.qvel.numpy()[w],
  ])


NSTEP = 15


def _drive(sim):
  ctrl = np.full((sim.nworld, 1), -0.2, dtype=np.float32)  # the ball presses down at 20 cm/s
  sim.data.ctrl.assign(ctrl)
  sim.step(NSTEP)


# The sponges' solves per substep are chosen at load for the stiffest, lightest sponge, so the
# batched scene is loaded at the largest `young` (and the default, smallest `density`) and lowered
# per world, as the tasks do; each single scene fixes the same solves (`solves`) and sets its value
# in the MJCF
STIFFEST = {"young": SPONGE_KEYS["young"]}


def _load_stiffest(nworld):
  sim = mjsponge.load(_scene(sponge_extra=STIFFEST), nworld=nworld, device="cpu")
  sim.set_param("sponge", "young", float(_default("sponge", "young")))
  return sim


@pytest.fixture(scope="module")
def batched():
  keys = list(SPONGE_KEYS) + list(FLUID_KEYS)
  sim = _load_stiffest(nworld=len(keys) + 1)
  for w, key in enumerate(keys, start=1):
    body, value = ("sponge", SPONGE_KEYS[key]) if key in SPONGE_KEYS else ("water", FLUID_KEYS[key])
    vals = np.array([float(_default(body, key))] * sim.nworld)
    vals[w] = value
    sim.set_param(body, key, vals)
  sim.reset()  # saturation and the pore water as a fresh load with these values would have them
  _drive(sim)
  return sim, keys


def _default(body, key):
  from mjsponge.loading import config  # pylint: disable=import-outside-toplevel

  spec = config.SPONGE_SPEC if body == "sponge" else config.FLUID_SPEC
  return {k.name: k.default for k in spec}[key]


@pytest.mark.parametrize("key", list(SPONGE_KEYS) + list(FLUID_KEYS))
def test_a_world_with_its_own_value_matches_a_scene_that_sets_it(batched, key):
  sim, keys = batched
  w = keys.index(key) + 1
  solves = {"solves": sim.sponge_cycles}
  if key in SPONGE_KEYS:
    alone = mjsponge.load(_scene(sponge_extra={key: SPONGE_KEYS[key], **solves}), device="cpu")
  else:
    alone = mjsponge.load(_scene(sponge_extra=solves, fluid_extra={key: FLUID_KEYS[key]}), device="cpu")
  assert (alone.nsubstep, alone.sponge_cycles) == (sim.nsubstep, sim.sponge_cycles)
  _drive(alone)
  mine, ref, base = _state(sim, w), _state(alone, 0), _state(sim, 0)
  # the value matters (world 0 kept the default) ...
  assert np.abs(ref - base).max() > 1e3 * max(np.abs(mine - ref).max(), 1e-9), key
  # ... and world w is the scene that sets it, bit for bit
  np.testing.assert_array_equal(mine, ref, err_msg=key)


def test_set_param_refuses_keys_that_change_counts_and_bad_values(batched):
  sim, _ = batched
  for key in ("size", "spacing", "saturation", "pin", "iterations", "shape"):
    with pytest.raises(mjsponge.ConfigError, match=f"'{key}'"):
      sim.set_param("sponge", key, 1.0)
  with pytest.raises(mjsponge.ConfigError, match="'porosity'.*must lie in"):
    sim.set_param("sponge", "porosity", 1.5)
  with pytest.raises(mjsponge.ConfigError, match="'smoothing'"):
    sim.set_param("water", "smoothing", 3.0)
  with pytest.raises(mjsponge.ConfigError, match="no sponge or fluid block"):
    sim.set_param("ball", "young", 1.0)
  with pytest.raises(ValueError, match="one per world"):
    sim.set_param("sponge", "young", np.ones(sim.nworld + 1))
  # a viscosity the substep chosen at load cannot carry stably
  with pytest.raises(mjsponge.ConfigError, match="viscosity bound"):
    sim.set_param("water", "viscosity", 10.0)
  assert sim.water_model.values["viscosity"][0] == pytest.approx(1e-6)  # refused: nothing changed
  # a sponge stiffer than the one the sponges' solves per substep were chosen for
  with pytest.raises(mjsponge.ConfigError, match="'young'.*stress wave"):
    sim.set_param("sponge", "young", 2.0 * STIFFEST["young"])


# -- the embedded step ------------------------------------------------------------------------


def test_the_embedded_step_matches_sim_step_exactly():
  # a wet scene with a moving body and a user force on it, which the coupling must keep
  xml = _scene()
  a = mjsponge.load(xml, device="cpu")
  b = mjsponge.load(xml, device="cpu")
  ball = a.mj_model.body("ball").id
  user = np.zeros((1, a.mj_model.nbody, 6), dtype=np.float32)
  user[0, ball, 2] = 0.3  # N, upwards
  for sim in (a, b):
    sim.data.ctrl.assign(np.full((1, 1), -0.2, dtype=np.float32))
    sim.data.xfrc_applied.assign(user)
  a.step(10)
  for _ in range(10):
    mjw.step1(b.model, b.data)
    b.couple()
    mjw.step2(b.model, b.data)
    b.uncouple()
  np.testing.assert_array_equal(_state(a, 0), _state(b, 0))
  np.testing.assert_array_equal(a.body_wrench(), b.body_wrench())
  np.testing.assert_array_equal(a.data.xfrc_applied.numpy(), user)  # the user's force is kept
  np.testing.assert_array_equal(b.data.xfrc_applied.numpy(), user)
  assert np.abs(a.body_wrench()[0, ball]).max() > 0  # the ball did feel the sponge and water


# -- device views -----------------------------------------------------------------------------


def test_device_views_alias_the_live_state():
  sim = mjsponge.load(_scene(), nworld=2, device="cpu")
  sim.step(2)
  sp, water = sim.sponges["sponge"], sim.fluids["water"]
  x = sp.positions(backend="warp")
  assert isinstance(x, wp.array) and x.shape == (sim.nworld, sp.count)
  before = sp.positions()
  shifted = before.copy()
  shifted[..., 0] += 0.001
  x.assign(shifted)  # through the device array: 1 mm sideways
  np.testing.assert_array_equal(sp.positions(), shifted)
  wv = water.velocities(backend="warp")
  assert wv.shape == (sim.nworld, water.count)
  wv.zero_()
  np.testing.assert_array_equal(water.velocities(), 0.0)
  # a water position written through the view is where the next step starts from
  wx = water.positions(backend="warp")
  xs = water.positions()
  xs[:, 0] = (0.0, 0.0, 0.1)  # particle 0 of every world lifted 10 cm above the pool, at rest
  wx.assign(xs)
  sim.step(1)
  z = water.positions()[:, 0, 2]
  assert np.all(np.abs(z - 0.1) < 0.005), z  # fell for one step, did not jump back into the pool
  assert sim.times().shape == (sim.nworld,)


def test_torch_views_share_the_state_memory():
  torch = pytest.importorskip("torch", reason="torch is an optional extra (pip install torch)")
  sim = mjsponge.load(_scene(), device="cpu")
  t = sim.sponges["sponge"].positions(backend="torch")
  assert isinstance(t, torch.Tensor) and tuple(t.shape) == (1, sim.sponges["sponge"].count, 3)
  t[..., 2] += 0.001  # in place, through torch
  np.testing.assert_allclose(sim.sponges["sponge"].positions()[..., 2], t.numpy()[..., 2])


def test_views_refuse_an_unknown_backend():
  sim = mjsponge.load(_scene(), device="cpu")
  with pytest.raises(ValueError, match="backend must be one of"):
    sim.sponges["sponge"].positions(backend="jax")


# -- divergence, per world ----------------------------------------------------------------------

PRESS = """
<mujoco>
  <extension><plugin plugin="mjsponge.sponge"/></extension>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.5 0.01"/>
    <body name="plate" mocap="true" pos="0 0 0.2"><geom name="plate" type="box" size="0.03 0.03 0.01"/></body>
    <body name="sponge" pos="0 0 0.0201">
      <plugin plugin="mjsponge.sponge"><config key="size" value="0.02 0.02 0.02"/><config key="spacing" value="0.01"/></plugin>
    </body>
  </worldbody>
</mujoco>"""


def test_a_sponge_deforming_faster_than_the_scene_explains_is_reported_per_world():
  sim = mjsponge.load(PRESS, nworld=3, device="cpu")
  view = sim.sponges["sponge"]
  sim.step(1)
  np.testing.assert_array_equal(sim.diverged(), [False, False, False])
  # world 0 is thrown sideways at 10 m/s, faster than anything in the scene explains, but as a
  # rigid body: no alarm. World 2's nodes scatter at 40 m/s about the rigid motion, as a blown
  # up lattice leaves them (a mocap plate teleported 1 cm into this sponge shoves its nodes at
  # only 1 m/s: measured, and rightly not an alarm)
  v = np.zeros((3, view.count, 3))
  v[0, :, 0] = 10.0
  rng = np.random.default_rng(0)
  v[2] = rng.normal(size=(view.count, 3))
  v[2] *= 40.0 / np.linalg.norm(v[2], axis=1, keepdims=True)
  view.set_velocities(v)
  np.testing.assert_array_equal(sim.diverged(), [False, False, True])
  fast = sim.speed_check.deform.numpy()[:, 0]
  bound = mjsponge.divergence.bound(sim.speed_check)[:, 0]
  assert fast[2] > bound[2] and fast[0] < 0.05 * bound[0], (fast, bound)
  with pytest.raises(mjsponge.SimulationDiverged, match=r"world 2: sponge 'sponge' was blown apart: its nodes deform at"):
    sim.check()
  sim.reset(np.array([False, False, True]))  # only the world that blew up
  np.testing.assert_array_equal(sim.diverged(), [False, False, False])
  sim.step(1)
  sim.check()
