"""The rule for how many threads share a particle's walk over the sponges' nodes."""

from types import SimpleNamespace

from mjsponge.lanes import MAX_LANES, TARGET_THREADS, lanes_for

CPU = SimpleNamespace(is_cuda=False)
CUDA = SimpleNamespace(is_cuda=True)


def test_the_cpu_walks_with_one_thread():
  assert lanes_for(CPU, 10) == 1


def test_few_particles_get_a_warp_each_and_many_get_one_thread():
  assert lanes_for(CUDA, 100) == MAX_LANES  # the squeeze scene: fastest at 32 on an H100
  assert lanes_for(CUDA, 8000) == 8  # the paper scene: fastest at 8 (5.8 ms at 32, 3.0 at 8)
  assert lanes_for(CUDA, TARGET_THREADS) == 1
  assert lanes_for(CUDA, 1_000_000) == 1
  for n in (3_000, 20_000, 50_000):
    lanes = lanes_for(CUDA, n)
    assert lanes & (lanes - 1) == 0 and n * lanes <= TARGET_THREADS < n * lanes * 2
