"""Where a step's GPU time goes: per kernel group, launches, GPU time and bytes against bandwidth.

  python benchmarks/kernels.py --out results.json        # CUDA only (Warp's kernel timing)

For each scene (the paper's scene of render.py, the Panda holding a dry sponge, the squeeze task),
a few MuJoCo steps run eagerly under `wp.timing_begin`, which records every kernel's GPU time; a
wrapper around `wp.launch` counts the bytes of the arrays each launch is handed (struct fields
included). Kernels are grouped by the module that holds them (water, sponge, pores, bodies,
MuJoCo Warp, ...). Per group and MuJoCo step: launches, GPU ms, bytes, and the achieved bandwidth
as a fraction of the card's device-to-device copy bandwidth measured in the same run. The bytes
count each array handed to a launch once, whole: for a kernel that reads its arrays once that is
its compulsory traffic; neighbour loops read more, gathers on a subset less. Also reported: the
step's wall time replayed as a CUDA graph, so that the gap between the two is the time the card
spends between kernels (launch latency and dependency waits).
"""

from __future__ import annotations

import argparse
import collections
import os
import time

import warp as wp

from mjsponge import lanes

import render
import results_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = {
  "paper": None,  # render.paper_scene()
  "panda_dry_sponge": os.path.join(ROOT, "models", "robots", "panda_gripper.xml"),
  "squeeze": os.path.join(ROOT, "models", "robots", "squeeze.xml"),
}


def _nbytes(arg) -> int:
  if isinstance(arg, wp.array):
    return int(arg.size * wp.types.type_size_in_bytes(arg.dtype))
  cls = getattr(arg, "_cls", None)
  if cls is not None and hasattr(cls, "vars"):
    return sum(_nbytes(getattr(arg, name)) for name in cls.vars)
  return 0


def _group(module: str) -> str:
  if module.startswith("mujoco_warp"):
    return "mujoco_warp"
  if module.startswith("mjsponge."):
    return module[len("mjsponge."):]
  return module.split(".")[0]


class LaunchBytes:
  """Wraps wp.launch: per kernel key, its module's group, launches and bytes handed to it."""

  def __init__(self):
    self.launches = collections.Counter()
    self.bytes = collections.Counter()
    self.group = {}
    self.mangled = {}  # the CUDA function's name (Warp's timing reports it) -> kernel key
    self._orig = None

  def _record(self, kernel, inputs, outputs):
    key = kernel.key
    # MuJoCo Warp builds kernels inside functions: their module is named for the function
    self.group[key] = _group(getattr(kernel.func, "__module__", None) or kernel.module.name)
    try:
      self.mangled[kernel.get_mangled_name()] = key
    except RuntimeError:  # no hash yet: its timing rows then go by the mangled name
      pass
    self.launches[key] += 1
    self.bytes[key] += sum(_nbytes(a) for a in list(inputs or ()) + list(outputs or ()))

  def __enter__(self):
    self._orig = (wp.launch, wp.launch_tiled)
    launch_, tiled_ = self._orig

    # recorded after the launch: a kernel that MuJoCo Warp builds inside a function may first get
    # its module's hash, which its mangled name needs, when it is launched
    def launch(kernel, dim=None, inputs=(), outputs=(), *args, **kwargs):
      r = launch_(kernel, dim, inputs, outputs, *args, **kwargs)
      self._record(kernel, inputs, outputs)
      return r

    def launch_tiled(kernel, dim=None, inputs=(), outputs=(), *args, **kwargs):
      r = tiled_(kernel, *args, dim=dim, inputs=inputs, outputs=outputs, **kwargs)
      self._record(kernel, inputs, outputs)
      return r

    wp.launch, wp.launch_tiled = launch, launch_tiled
    return self

  def __exit__(self, *exc):
    wp.launch, wp.launch_tiled = self._orig

  def key(self, timing_name: str) -> str:
    name = timing_name.split(" ")[-1]
    return self.mangled.get(name, name)


def copy_bandwidth(device, nbytes=1 << 30) -> float:
  """Device-to-device copy bandwidth, GB/s (bytes read plus bytes written)."""
  a = wp.zeros(nbytes // 4, dtype=float, device=device)
  b = wp.zeros_like(a)
  wp.copy(b, a)
  wp.synchronize_device(device)
  n = 10
  t = time.perf_counter()
  for _ in range(n):
    wp.copy(b, a)
  wp.synchronize_device(device)
  return 2 * nbytes * n / (time.perf_counter() - t) / 1e9


def profile(name, device, steps, bandwidth, solve="auto", nworld=1):
  import mjsponge

  sim = mjsponge.load(SCENES[name] or render.paper_scene(), nworld=nworld, device=device)
  from mjsponge.sponge.solver import use_fused  # pylint: disable=import-outside-toplevel

  # fixed, so that the eager launches profiled below run the solve the graph runs ("auto": the
  # rule's choice for a captured step; "exact" and "search" as `--solve` says)
  auto = use_fused(sim.sponge_model, device, sim.nworld, captured=True)
  sim.sponge_model.fused_solve = auto if solve in ("auto", "search", "exact") else solve != "colors"
  sim.sponge_model.shared_solve = solve == "shared"
  sim.sponge_model.fast_math = solve not in ("exact", "search")
  sim.sponge_model.candidates = solve != "search"
  sim.check_every = 10**9
  sim.step(3)  # compile, capture
  wp.synchronize_device(device)
  t = time.perf_counter()
  sim.step(steps)
  wp.synchronize_device(device)
  graph_ms = (time.perf_counter() - t) / steps * 1e3
  from mjsponge import stepper

  def eager(n):  # the same step, launched kernel by kernel
    with wp.ScopedDevice(device):
      for _ in range(n):
        stepper.step(sim)
        sim._count_step()

  eager(1)
  with LaunchBytes() as lb:
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN | wp.TIMING_MEMCPY | wp.TIMING_MEMSET)
    t = time.perf_counter()
    eager(steps)
    wp.synchronize_device(device)
    eager_ms = (time.perf_counter() - t) / steps * 1e3
    timings = wp.timing_end()
  gpu = collections.defaultdict(float)
  count = collections.Counter()
  for r in timings:
    key = lb.key(r.name)
    gpu[key] += r.elapsed
    count[key] += 1
  groups = {}
  for key in set(gpu) | set(lb.launches):
    g = lb.group.get(key, "builtin/memcpy")
    row = groups.setdefault(g, {"launches": 0, "gpu_ms": 0.0, "bytes": 0, "kernels": {}})
    n = max(lb.launches.get(key, 0), count.get(key, 0))
    row["launches"] += n / steps
    row["gpu_ms"] += gpu.get(key, 0.0) / steps
    row["bytes"] += lb.bytes.get(key, 0) / steps
    row["kernels"][key] = {"launches": n / steps, "gpu_ms": gpu.get(key, 0.0) / steps, "bytes": lb.bytes.get(key, 0) / steps}
  for row in groups.values():
    row["GB_per_s"] = row["bytes"] / (row["gpu_ms"] * 1e-3) / 1e9 if row["gpu_ms"] > 0 else None
    row["fraction_of_copy_bandwidth"] = row["GB_per_s"] / bandwidth if row["GB_per_s"] else None
    row["us_per_launch"] = row["gpu_ms"] * 1e3 / row["launches"] if row["launches"] else None
  out = {
    **render.describe(sim), "scene": name, "graph_ms_per_step": graph_ms, "eager_ms_per_step": eager_ms,
    "gpu_ms_per_step": sum(r["gpu_ms"] for r in groups.values()), "launches_per_step": sum(r["launches"] for r in groups.values()),
    "groups": groups, "pore_lanes": sim.pores.lanes if sim.pores is not None else None,
  }
  return out


def main():
  ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  ap.add_argument("--scenes", nargs="*", default=list(SCENES), choices=list(SCENES))
  ap.add_argument("--steps", type=int, default=5)
  ap.add_argument("--nworld", type=int, nargs="*", default=[1], help="worlds batched, each in turn")
  ap.add_argument("--solve", nargs="*", default=["auto"], choices=["auto", "search", "exact", "fused", "shared", "colors"],
                  help="the sponge solve, each in turn: chosen by the rule (auto; exact: without fast math; search: the solve as before the "
                       "candidates were gathered, exact and searching the contacts in every iteration), one launch per substep (its nodes in global or, where "
                       "they fit, shared memory), one per colour")
  ap.add_argument("--lanes", type=int, nargs="*", default=[None], choices=[1, 2, 4, 8, 16, 32], metavar="L",
                  help="the pore kernels' most threads per particle (a power of two within a CUDA warp), each in turn "
                       "(default: mjsponge.lanes.MAX_LANES); the rule may give a scene fewer")
  ap.add_argument("--out", default=None)
  args = ap.parse_args()
  wp.config.log_level = wp.LOG_WARNING
  wp.init()
  device = wp.get_device("cuda")
  bw = copy_bandwidth(device)
  res = {"device": str(device), "device_name": device.name, "copy_GB_per_s": bw, "scenes": []}
  print(f"copy bandwidth {bw:.0f} GB/s", flush=True)
  default_lanes = lanes.MAX_LANES
  for name, solve, nl, nw in ((n, s, l, w) for n in args.scenes for s in args.solve for l in args.lanes for w in args.nworld):
    lanes.MAX_LANES = default_lanes if nl is None else nl  # read by lanes_for when the scene loads
    r = profile(name, device, args.steps, bw, solve, nw)
    r["solve"] = solve
    r["max_lanes"] = lanes.MAX_LANES
    res["scenes"].append(r)
    lanes.MAX_LANES = default_lanes
    results_file.save(args.out, res)
    print(f"{name} x {nw} ({solve}, lanes {r['pore_lanes']} of at most {r['max_lanes']}): {r['particles']} particles, {r['sponge_nodes']} nodes, {r['substeps']} substeps; per MuJoCo step: graph "
          f"{r['graph_ms_per_step']:.3f} ms, eager {r['eager_ms_per_step']:.3f} ms, kernels {r['gpu_ms_per_step']:.3f} ms in "
          f"{r['launches_per_step']:.0f} launches", flush=True)
    for g, row in sorted(r["groups"].items(), key=lambda kv: -kv[1]["gpu_ms"]):
      frac = row["fraction_of_copy_bandwidth"]
      print(f"  {g:<22s} {row['launches']:7.0f} launches {row['gpu_ms']:8.3f} ms {row['bytes'] / 1e6:9.2f} MB "
            f"{(row['GB_per_s'] or 0):8.1f} GB/s ({(frac or 0) * 100:5.1f}% of copy) {row['us_per_launch'] or 0:7.2f} us/launch", flush=True)


if __name__ == "__main__":
  main()
