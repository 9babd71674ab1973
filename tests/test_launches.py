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


def test_a_captured_step_runs_the_colour_launches_beyond_a_few_worlds(wet, monkeypatch):
  """On CUDA the solve runs as the fused launch where its colours fit one block, for up to
  FUSED_MAX_WORLDS worlds launched eagerly and FUSED_MAX_WORLDS_CAPTURED while the step is captured
  in a CUDA graph (replayed, the colour launches win beyond a few worlds: NOTES.md, H100
  2026-12-22), as colour launches otherwise, and always fused on the CPU. Devices stubbed; the
  block's size limit raised so that this sponge counts as small, then lowered under it."""
  from types import SimpleNamespace

  from mjsponge.sponge import solver

  monkeypatch.setattr(solver, "FUSED_MAX_COLOR", 10**9)
  monkeypatch.setattr(wet.sponge_model, "fused_solve", None)
  model = wet.sponge_model
  cuda = lambda capturing: SimpleNamespace(is_cuda=True, is_capturing=capturing)  # noqa: E731
  assert solver.FUSED_MAX_WORLDS_CAPTURED < solver.FUSED_MAX_WORLDS
  assert solver.use_fused(model, cuda(False))
  assert solver.use_fused(model, cuda(True))
  assert solver.use_fused(model, cuda(False), nworld=solver.FUSED_MAX_WORLDS)
  assert not solver.use_fused(model, cuda(False), nworld=solver.FUSED_MAX_WORLDS + 1)
  assert solver.use_fused(model, cuda(True), nworld=solver.FUSED_MAX_WORLDS_CAPTURED)
  assert not solver.use_fused(model, cuda(True), nworld=solver.FUSED_MAX_WORLDS_CAPTURED + 1)
  assert not solver.use_fused(model, cuda(False), nworld=solver.FUSED_MAX_WORLDS_CAPTURED + 1, captured=True)
  assert solver.use_fused(model, cuda(True), nworld=solver.FUSED_MAX_WORLDS_CAPTURED + 1, captured=False)
  monkeypatch.setattr(solver, "FUSED_MAX_COLOR", int(np.max(np.diff(model.color_start))) - 1)
  assert not solver.use_fused(model, cuda(True))
  assert not solver.use_fused(model, cuda(False))
  assert solver.use_fused(model, SimpleNamespace(is_cuda=False, is_capturing=True))
