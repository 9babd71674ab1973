"""CUDA-only behaviour: the whole step is captured once as a graph and replayed."""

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
