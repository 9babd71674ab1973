"""CUDA-only behaviour: the whole step captured once as a graph and replayed, simulations on the
CPU and the GPU side by side in one process, the fused sponge solve on the card."""

import os

import numpy as np
import pytest
import warp as wp

import mjsponge

ROOT = os.path.dirname(os.path.dirname(__file__))
cuda = pytest.mark.skipif(not wp.is_cuda_available(), reason="needs a CUDA device (CI and this CPU machine have none)")


@cuda
@pytest.mark.parametrize("scene", ["tank.xml", "sponge_hang.xml", "ball_on_wet_sponge.xml"])
def test_graph_replay_matches_cpu(scene):
  path = os.path.join(ROOT, "models", scene)
  gpu = mjsponge.load(path, nworld=2, device="cuda")
  cpu = mjsponge.load(path, nworld=2, device="cpu")
  for sim in (gpu, cpu):
    sim.step(20)
  assert gpu._graph is not None, "the step was not captured as a CUDA graph"
  for views in ((gpu.fluids, cpu.fluids), (gpu.sponges, cpu.sponges)):
    for name in views[0]:
      a, b = views[0][name].positions(), views[1][name].positions()
      assert np.isfinite(a).all()
      # float32 reductions differ in order between devices; the motion must still agree closely
      np.testing.assert_allclose(a, b, atol=2e-3, err_msg=f"{scene}: {name}")
  np.testing.assert_allclose(gpu.data.qpos.numpy(), cpu.data.qpos.numpy(), atol=2e-3)


@cuda
@pytest.mark.parametrize("shared", [False, True], ids=["global", "shared"])
def test_fused_solve_matches_the_colour_launches_on_the_card(shared):
  """Exact arithmetic (`fast_math` off; the shared solve has no fast variant, and with it the
  fused launch's contacts are fast where the colour launches' are not)."""
  path = os.path.join(ROOT, "models", "sponge_hang.xml")
  launches, fused = (mjsponge.load(path, nworld=4, device="cuda") for _ in range(2))
  launches.sponge_model.fused_solve = False
  fused.sponge_model.fused_solve = True
  for sim in (launches, fused):
    sim.sponge_model.fast_math = False
  fused.sponge_model.shared_solve = shared
  from mjsponge.sponge.solver import use_shared  # pylint: disable=import-outside-toplevel

  assert use_shared(fused.sponge_model, fused.device) == shared
  for sim in (launches, fused):
    sim.sponges["sponge"].set_velocities(np.array([0.2, 0.0, -0.1]))
    sim.step(30)
  a, b = launches.sponges["sponge"].positions(), fused.sponges["sponge"].positions()
  assert np.isfinite(b).all()
  # the same arithmetic per tet; only the atomic sums into the holder's wrench differ in order
  np.testing.assert_allclose(b, a, atol=1e-5)


def _thrown(sims, velocity, steps):
  """Both simulations' sponge thrown with `velocity` (m/s) and stepped `steps` times: how far the
  first one's nodes moved, how far apart the two end (m), and their positions."""
  x0 = sims[0].sponges["sponge"].positions()
  for sim in sims:
    sim.sponges["sponge"].set_velocities(np.array(velocity))
    sim.step(steps)
  a, b = (sim.sponges["sponge"].positions() for sim in sims)
  assert np.isfinite(b).all()
  return np.abs(a - x0).max(), np.abs(b - a).max(), a, b


@cuda
@pytest.mark.parametrize("shape", [(96, None), (96, 168), (64, None)], ids=["96", "96-regs168", "64"])
def test_fused_solve_in_smaller_blocks_matches_the_full_block_on_the_card(shape):
  """The Panda's sponge (largest colour 90 tets) solved with fewer threads per world
  (`SpongeModel.fused_block`: 64 takes two sweeps of the block for a colour), under a register cap
  (`fused_regs`: spills, if any, must not change a result): the same tets in the same colour order
  as 256 threads, so after 10 steps the nodes agree within the atomic sums' reordering (the
  bound of the fused solve against the colour launches)."""
  path = os.path.join(ROOT, "models", "robots", "panda_gripper.xml")
  full, small = (mjsponge.load(path, nworld=2, device="cuda") for _ in range(2))
  for sim in (full, small):
    sim.sponge_model.fused_solve = True
  small.sponge_model.fused_block, small.sponge_model.fused_regs = shape
  moved, apart, a, b = _thrown((full, small), [0.0, 0.1, -0.2], 10)
  print(f"block {shape}: moved {moved * 1e3:.3f} mm, apart {apart * 1e6:.3f} um")
  assert moved > 1e-4
  np.testing.assert_allclose(b, a, atol=1e-5)


@cuda
def test_views_on_the_card_alias_the_state():
  sim = mjsponge.load(os.path.join(ROOT, "models", "ball_on_wet_sponge.xml"), nworld=2, device="cuda")
  sim.step(3)
  x = sim.sponges["sponge"].positions(backend="warp")
  assert x.device.is_cuda and x.shape == (2, sim.sponges["sponge"].count)
  x.assign(x.numpy() + np.float32(0.0))  # written through the device array
  w = sim.fluids["water"].positions(backend="warp")
  assert w.device.is_cuda
  sim.step(2)
  assert np.isfinite(sim.fluids["water"].positions()).all()


@cuda
@pytest.mark.parametrize("lanes", [2, 8, 32])
def test_pore_walks_shared_by_lanes_match_one_thread_per_item(lanes):
  """The pore kernels' lanes (`mjsponge.lanes`) sum each particle's nodes, and each node's
  particles, in another order than one thread does, and nothing else: the wet sponge moves the
  same either way."""
  path = os.path.join(ROOT, "models", "ball_on_wet_sponge.xml")
  one, shared = (mjsponge.load(path, nworld=2, device="cuda") for _ in range(2))
  assert shared.pores.lanes > 1, "the lanes rule gave this scene one thread per particle"
  assert shared.pores.node_lanes > 1, "the lanes rule gave this scene one thread per node"
  one.pores.lanes = one.pores.node_lanes = 1
  shared.pores.lanes = shared.pores.node_lanes = lanes
  for sim in (one, shared):
    sim.step(20)
  for kind in ("fluids", "sponges"):
    for name, view in getattr(one, kind).items():
      a, b = view.positions(), getattr(shared, kind)[name].positions()
      assert np.isfinite(b).all()
      np.testing.assert_allclose(b, a, atol=1e-4, err_msg=name)


def _dam_breaks_apart(configure, unchanged: str):
  """Two dam breaks on the card, made to differ by configure(one, other), 2 steps each: asserts
  that the water moved, that the two differ, and by at most a thousandth of the motion (float32
  rounding in another order or precision, where a wrong pair term would move the water by a good
  fraction of its motion). Returns the two simulations and the start positions."""
  path = os.path.join(ROOT, "models", "dam_break.xml")
  one, other = (mjsponge.load(path, nworld=2, device="cuda") for _ in range(2))
  configure(one, other)
  x0 = one.fluids["water"].positions()
  for sim in (one, other):
    sim.step(2)
  a, b = one.fluids["water"].positions(), other.fluids["water"].positions()
  assert np.isfinite(b).all()
  moved, apart = np.abs(a - x0).max(), np.abs(b - a).max()
  print(f"2 steps: moved {moved * 1e3:.3f} mm, apart {apart * 1e6:.4f} um")
  assert moved > 2e-4, "the water did not move: the test would compare nothing"
  assert apart > 0.0, f"no difference: {unchanged}"
  assert apart <= 1e-3 * moved, (moved, apart)
  return one, other, x0


@cuda
@pytest.mark.parametrize("lanes", [2, 8, 32])
def test_water_walks_shared_by_lanes_match_one_thread_per_particle(lanes):
  """The water's density and force passes with a particle's neighbours shared by lanes: the sums
  in another order, nothing else. After the dam break's first 2 steps (42 substeps; the column's
  edge has moved 0.5 mm) the two agree within a thousandth of that motion: float32 rounding in
  another order, where a lane's share of the neighbours lost or counted twice would change the
  density by a good fraction and the motion with it. Measured on an H100 (2026-12-22): 0.18 mm
  apart after 20 steps of 17 mm, as a reordering grows in the splash."""
  def configure(one, shared):
    one.water_state.lanes = 1
    shared.water_state.lanes = lanes

  one, shared, x0 = _dam_breaks_apart(configure, "the lanes did not share the walks")
  # later the splash grows any reordering; 18 more steps show by how much (printed, not bounded)
  for sim in (one, shared):
    sim.step(18)
  a, b = one.fluids["water"].positions(), shared.fluids["water"].positions()
  assert np.isfinite(b).all()
  print(f"20 steps: moved {np.abs(a - x0).max() * 1e3:.3f} mm, apart {np.abs(b - a).max() * 1e3:.4f} mm")


@cuda
@pytest.mark.parametrize("fused", [True, False], ids=["fused", "colours"])
def test_solve_with_fast_math_follows_the_exact_one_on_the_card(fused):
  """`SpongeModel.fast_math` (approximate division and square root in the tet projections, the
  default on CUDA): a hanging sponge thrown sideways, 30 steps; the nodes of the fast and the
  exact solve agree within 1% of how far they moved."""
  path = os.path.join(ROOT, "models", "sponge_hang.xml")
  exact, fast = (mjsponge.load(path, nworld=4, device="cuda") for _ in range(2))
  for sim in (exact, fast):
    sim.sponge_model.fused_solve = fused
  exact.sponge_model.fast_math = False
  assert fast.sponge_model.fast_math
  moved, apart, _, _ = _thrown((exact, fast), [0.2, 0.0, -0.1], 30)
  print(f"moved {moved * 1e3:.3f} mm, apart {apart * 1e3:.5f} mm")
  assert apart > 0.0, "no difference: the fast kernels did not run"
  assert apart <= 0.01 * moved, (moved, apart)


@cuda
def test_water_with_fast_math_follows_the_exact_one_on_the_card():
  """`FluidModel.fast_math` (the water's and the pores' pair walks with approximate division and
  square root, the default on CUDA). The dam break's first 2 steps (the column's edge moves 0.5
  mm): fast and exact within a thousandth of the motion, the bound of the lanes' reordering
  above, which a wrong pair term (a lost or doubled share of a neighbour) would exceed many times.
  Then the wet sponge under the ball (the five pore walks), 20 steps: within 1e-4 m, as the pore
  lanes' test; and, since the nodes' forces are atomic sums in no fixed order, its pore passes
  once more on one state, exact and fast: the particles' node sums and accelerations and the
  nodes' saturations must differ (the fast kernels ran) by less than 1e-4 of their size."""
  def configure(one, fast):
    one.water_model.fast_math = False
    assert fast.water_model.fast_math

  _dam_breaks_apart(configure, "the fast kernels did not run")
  path = os.path.join(ROOT, "models", "ball_on_wet_sponge.xml")
  one, fast = (mjsponge.load(path, nworld=2, device="cuda") for _ in range(2))
  one.water_model.fast_math = False
  for sim in (one, fast):
    sim.step(20)
  for kind in ("fluids", "sponges"):
    for name, view in getattr(one, kind).items():
      a, b = view.positions(), getattr(fast, kind)[name].positions()
      assert np.isfinite(b).all()
      print(f"wet sponge, 20 steps, {name}: apart {np.abs(b - a).max() * 1e6:.3f} um")
      np.testing.assert_allclose(b, a, atol=1e-4, err_msg=name)
  fm, fs, ss, pores = fast.water_model, fast.water_state, fast.sponge_state, fast.pores
  rho = wp.clone(fs.rho)  # the pore pass adds the nodes' solid share to the density in place
  out = {}
  for on in (False, True):
    fm.fast_math = on
    wp.copy(fs.rho, rho)
    with wp.ScopedDevice(fast.device):
      pores.densities(fm, fs, ss)
      pores.forces(fm, fs)
    out[on] = {"chi": pores.chi.numpy().copy(), "acc": fs.acc_ext.numpy().copy(), "saturation": ss.saturation.numpy().copy()}
  for key in out[True]:
    a, b = out[False][key], out[True][key]
    scale, apart = np.abs(a).max(), np.abs(b - a).max()
    print(f"pore pass, {key}: apart {apart:.3g} of {scale:.3g}")
    assert scale > 0.0 and np.isfinite(b).all(), key
    assert apart <= 1e-4 * scale, (key, apart, scale)
  assert any(np.abs(out[True][k] - out[False][k]).max() > 0.0 for k in out[True]), "no difference: the pores' fast kernels did not run"
