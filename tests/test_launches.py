"""What one step costs the device in launches and allocations, counted on the CPU.

Timings need a GPU (benchmarks/); the structure that sets them does not: a step must allocate
nothing (it is replayed as one CUDA graph), and the fused sponge solve must replace the colour
launches (24 per iteration, the contact pass and the surfaces' push and apply) by one launch per
solve (beside the surfaces' BVH refit, which both paths share).
"""

import contextlib
import os
import traceback

import numpy as np
import pytest
import warp as wp

import mjsponge
from mjsponge.sponge import lattice

ROOT = os.path.dirname(os.path.dirname(__file__))


@contextlib.contextmanager
def counted():
  """Counts launches (wp.launch, wp.launch_tiled) and allocations by the CPU device's allocator
  while active; allocations made inside MuJoCo Warp's own step count apart (`alloc_mjw`)."""
  counts = {"launch": 0, "alloc": 0, "alloc_mjw": 0}
  launch, launch_tiled = wp.launch, wp.launch_tiled
  allocator = wp.get_device("cpu").get_allocator()
  alloc = allocator.allocate

  def counting_launch(*args, **kwargs):
    counts["launch"] += 1
    return launch(*args, **kwargs)

  def counting_launch_tiled(*args, **kwargs):
    counts["launch"] += 1
    return launch_tiled(*args, **kwargs)

  def counting_alloc(*args, **kwargs):
    inside_mjw = any("mujoco_warp" in f.filename for f in traceback.extract_stack())
    counts["alloc_mjw" if inside_mjw else "alloc"] += 1
    return alloc(*args, **kwargs)

  try:
    wp.launch, wp.launch_tiled, allocator.allocate = counting_launch, counting_launch_tiled, counting_alloc
    yield counts
  finally:
    wp.launch, wp.launch_tiled = launch, launch_tiled
    del allocator.allocate  # the class method again


def test_the_counter_sees_an_allocation():
  with counted() as c:
    wp.zeros(4, dtype=float, device="cpu")
  assert c["alloc"] == 1


@pytest.fixture(scope="module")
def wet():
  # two solves per water substep, so that the counts see the sponges' cycles and their poses
  with open(os.path.join(ROOT, "models", "ball_on_wet_sponge.xml")) as f:
    xml = f.read().replace('<plugin plugin="mjsponge.sponge">', '<plugin plugin="mjsponge.sponge"><config key="solves" value="2"/>', 1)
  sim = mjsponge.load(xml, nworld=2, device="cpu")
  assert sim.sponge_cycles == 2
  return sim


def _step_counts(sim, fused):
  sim.sponge_model.fused_solve = fused
  sim.step(1)  # warm up: kernels loaded, lazily built buffers made
  with counted() as c:
    sim.step(1)
  return c


def test_a_step_allocates_nothing(wet):
  # MuJoCo Warp's step1/step2 allocate temporaries on the CPU (31 here; on CUDA they come from the
  # graph's memory pool); the water, the sponges and their couplings allocate nothing
  for fused in (False, True):
    c = _step_counts(wet, fused)
    assert c["launch"] > 0  # the counter sees the step's launches
    assert c["alloc"] == 0, f"{c['alloc']} arrays allocated in one step (fused={fused})"


def test_the_fused_solve_launches_once_per_substep(wet):
  colours = _step_counts(wet, False)["launch"]
  fused = _step_counts(wet, True)["launch"]
  sm = wet.sponge_model
  nonempty = int(np.count_nonzero(np.diff(sm.color_start)))
  # colour passes, the contact pass, the surfaces' push and its apply (`selfcontact`)
  per_substep = sm.iterations * (nonempty + 3)
  assert colours - fused == wet.nsubstep * wet.sponge_cycles * (per_substep - 1), (colours, fused)
  assert nonempty == lattice.NCOLOR


def test_the_fused_solve_runs_at_any_world_count_in_a_block_fitted_to_them(wet, monkeypatch):
  """On CUDA the solve runs as the fused launch wherever its largest colour fits one block, at any
  world count, and as colour launches otherwise; always fused on the CPU (NOTES.md, H200
  2026-12-25: fused wins from 1 to 4,096 worlds once its shape follows them). Its shape: 256
  threads up to one world per SM, beyond that the largest colour's warps under FUSED_BATCH_REGS
  registers; the model's keys override it and bad values are refused. Devices stubbed; the
  block's size limit raised so that this sponge counts as small, then lowered under it."""
  from types import SimpleNamespace

  from mjsponge.sponge import solver

  monkeypatch.setattr(solver, "FUSED_MAX_COLOR", 10**9)
  monkeypatch.setattr(wet.sponge_model, "fused_solve", None)
  model = wet.sponge_model
  cuda = SimpleNamespace(is_cuda=True, is_capturing=True, sm_count=132)
  for nworld in (1, 16, 17, 4096):
    assert solver.use_fused(model, cuda, nworld=nworld)
  ncolor = int(np.max(np.diff(model.color_start)))
  warps = -(-ncolor // 32) * 32
  assert solver.fused_shape(model, cuda, 132) == (solver.FUSED_BLOCK, None)
  assert solver.fused_shape(model, cuda, 133) == (min(warps, solver.FUSED_BLOCK), solver.FUSED_BATCH_REGS if warps < 256 else None)
  # the Panda's sponge: a largest colour of 90 tets takes 96 threads under the cap beyond one world per SM
  panda = SimpleNamespace(color_start=np.array([0, 90, 170, 255]), fused_block=None, fused_regs=None)
  assert solver.fused_shape(panda, cuda, 133) == (96, solver.FUSED_BATCH_REGS)
  assert solver.fused_shape(panda, SimpleNamespace(is_cuda=True, sm_count=16), 17) == (96, solver.FUSED_BATCH_REGS)
  assert solver.fused_shape(panda, SimpleNamespace(is_cuda=True, sm_count=16), 16) == (solver.FUSED_BLOCK, None)
  monkeypatch.setattr(model, "fused_block", 64)
  assert solver.fused_shape(model, cuda, 1) == (64, None)
  monkeypatch.setattr(model, "fused_block", 512)
  assert solver.fused_shape(model, cuda, 1) == (512, 128)  # 64k registers shared by 512 threads
  for block, regs in ((48, None), (2048, None), (256, 255 * 2), (288, 227)):  # 227 takes 232 a thread: 66,816
    monkeypatch.setattr(model, "fused_block", block)
    monkeypatch.setattr(model, "fused_regs", regs)
    with pytest.raises(ValueError, match="fused_"):
      solver.fused_shape(model, cuda, 1)
  monkeypatch.setattr(solver, "FUSED_MAX_COLOR", ncolor - 1)
  assert not solver.use_fused(model, cuda, nworld=1)
  assert solver.use_fused(model, SimpleNamespace(is_cuda=False, is_capturing=True))
