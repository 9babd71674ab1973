"""Kernels compiled a second time with CUDA's fast math, and the choice between the two.

Fast math is approximate division and square root (within 2 ulp), the hardware's logarithm and
exponential, and denormals flushed to zero. The neighbour walks are chains of divisions (a
particle's pair terms divide by both densities and by the distance) and the tet projections chains
of square roots and divisions, so on a card both run in fewer instructions. The CPU ignores the
option, so a CPU run is exact either way. `SpongeModel.fast_math` and `FluidModel.fast_math` (on
by default) pick the variant for their kernels; docs/physics.md ("Fast math") says what was
measured against the exact ones.
"""

from __future__ import annotations

import warp as wp

_FAST = {}  # kernel -> its fast-math variant


def variant(kernel: wp.Kernel) -> wp.Kernel:
  """`kernel` in a module of its own, compiled with fast math (without adjoints, as every kernel
  of the step)."""
  fast = wp.kernel(kernel.func, module="unique", module_options={"fast_math": True, "enable_backward": False})
  _FAST[kernel] = fast
  return fast


def choose(kernel: wp.Kernel, fast: bool, device) -> wp.Kernel:
  """The kernel to launch: its fast-math variant (`variant`) where `fast` and on CUDA."""
  if fast and wp.get_device(device).is_cuda:
    return _FAST[kernel]
  return kernel
