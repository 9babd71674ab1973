"""Several threads sharing one item's neighbour walk.

A water particle near a fine sponge has hundreds of nodes within its kernel (the squeeze scene: a
particle of 1 cm water walks all 993 nodes of its sponge), and one thread walking them in turn
waits on a memory load per node. The pore kernels therefore give each particle `lanes` threads
(a power of two up to 32, consecutive thread indices, so the group lies within one CUDA warp):
each lane takes every lanes-th entry of each run of cells (`grid.neighbour_run`) and the lanes' partial sums are combined by
warp shuffles in a fixed order (the nodes' side of the pair forces is still summed by atomic adds,
in no fixed order, as with one thread). On the CPU a launch runs its threads in turn and lanes is
1: the walk and its sums are the single thread's, in its order.

The water's own neighbour loops (density and forces) share a particle's walk over its neighbours
the same way, and the nodes' walks over the water around them (`node_pressure`, `node_lump`) a
node's (lanes from the nodes' count: a thousand nodes walked one thread each kept four blocks
busy for 30 us a launch on an H100).
"""

from __future__ import annotations

import warp as wp

MAX_LANES = 32  # one CUDA warp
# Threads a pore launch aims at: enough to fill a card, few enough that particles far from any
# node (one cell lookup each) do not pay the lanes' overhead many times over. Measured on an H100
# (2026-12-22, benchmarks/kernels.py --lanes): the paper scene's 8,000 particles took 5.8 ms of
# pore kernels per step at 32 lanes, 3.0 at 8 and 3.1 at 2; the squeeze scene's 100 took 1.3 ms at
# 32, 2.5 at 8 and 6.6 at 2. Of the lanes measured, 2^16 gives each of them its fastest.
TARGET_THREADS = 1 << 16


def lanes_for(device, nitem: int) -> int:
  """Threads per item for a launch over nitem items: 1 on the CPU; on CUDA the largest power of
  two up to MAX_LANES that keeps nitem x lanes within TARGET_THREADS."""
  if not device.is_cuda:
    return 1
  lanes = 1
  while lanes < MAX_LANES and nitem * lanes * 2 <= TARGET_THREADS:
    lanes *= 2
  return lanes


_MASK = """
  unsigned lane_in_warp = threadIdx.x & 31u;
  unsigned group = lanes >= 32 ? 0xffffffffu : ((1u << lanes) - 1u) << (lane_in_warp & ~(unsigned)(lanes - 1));
"""


@wp.func_native(
  "auto s = v;\n#if defined(__CUDA_ARCH__)\n" + _MASK
  + "for (int o = lanes >> 1; o > 0; o >>= 1) s += __shfl_xor_sync(group, s, o);\n#endif\nreturn s;\n"
)
def lane_sum(v: float, lanes: int) -> float:
  """The sum of v over the item's lanes, in every lane (every lane of the group must call it)."""
  ...


@wp.func_native(
  "auto s = v;\n#if defined(__CUDA_ARCH__)\n" + _MASK
  + "for (int o = lanes >> 1; o > 0; o >>= 1) {\n"
  + "  s.c[0] += __shfl_xor_sync(group, s.c[0], o);\n"
  + "  s.c[1] += __shfl_xor_sync(group, s.c[1], o);\n"
  + "  s.c[2] += __shfl_xor_sync(group, s.c[2], o);\n}\n#endif\nreturn s;\n"
)
def lane_sum3(v: wp.vec3, lanes: int) -> wp.vec3:
  """lane_sum for a vector."""
  ...


@wp.func
def lane_sum33(m: wp.mat33, lanes: int) -> wp.mat33:
  """lane_sum for a 3x3 matrix, column by column."""
  c0 = lane_sum3(wp.vec3(m[0, 0], m[1, 0], m[2, 0]), lanes)
  c1 = lane_sum3(wp.vec3(m[0, 1], m[1, 1], m[2, 1]), lanes)
  c2 = lane_sum3(wp.vec3(m[0, 2], m[1, 2], m[2, 2]), lanes)
  return wp.matrix_from_cols(c0, c1, c2)
