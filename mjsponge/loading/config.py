"""Plugin config keys: their types, units, defaults and validation.

The attribute lists of the native plugin (plugin/mjsponge_plugin.c) must match
SPONGE_KEYS and FLUID_KEYS exactly (tests/test_plugin.py checks it): MuJoCo's
parser rejects any key the plugin does not declare.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Optional


@dataclasses.dataclass(frozen=True)
class Key:
  """One config key.

  kind: "float" (count numbers), "int" (one integer) or "str" (free text).
  check: returns an error message for a bad value, or None.
  """

  name: str
  kind: str
  default: Any
  unit: str
  doc: str
  count: int = 1
  check: Optional[Callable[[Any], Optional[str]]] = None


def _positive(v):
  vals = v if isinstance(v, tuple) else (v,)
  return None if all(x > 0 for x in vals) else "must be > 0"


def _nonnegative(v):
  vals = v if isinstance(v, tuple) else (v,)
  return None if all(x >= 0 for x in vals) else "must be >= 0"


def _open_unit(v):
  return None if 0.0 < v < 1.0 else "must lie in (0, 1)"


def _closed_unit(v):
  return None if 0.0 <= v <= 1.0 else "must lie in [0, 1]"


def _poisson(v):
  return None if -1.0 < v < 0.5 else "must lie in (-1, 0.5)"


def _on_off(v):
  return None if v in ("on", "off") else 'must be "on" or "off"'


def _domain(v):
  if not v:
    return None
  return None if all(v[i] < v[i + 3] for i in range(3)) else "needs xmin ymin zmin xmax ymax zmax with min < max"


def _min_iter(v):
  return None if v >= 1 else "must be >= 1"


FLUID_SPEC = (
  Key("size", "float", None, "m", "half extents of the initial block of water (required)", 3, _positive),
  Key("spacing", "float", None, "m", "particle spacing (required)", 1, _positive),
  Key("density", "float", 1000.0, "kg/m^3", "rest density", 1, _positive),
  Key("viscosity", "float", 1e-6, "m^2/s", "kinematic viscosity", 1, _nonnegative),
  Key("surface_tension", "float", 0.0, "N/m", "Akinci cohesion and curvature coefficient (0: off)", 1, _nonnegative),
  Key("artificial_viscosity", "float", 0.02, "1", "Monaghan alpha, stabilises the weakly compressible flow", 1, _nonnegative),
  Key("smoothing", "float", 2.0, "1", "kernel support radius in units of spacing", 1, _positive),
  Key("sound_speed", "float", 0.0, "m/s", "numerical speed of sound (0: 10 sqrt(2 g H) of the tallest block)", 1, _nonnegative),
  Key("cfl", "float", 0.2, "1", "substep bound dt <= cfl * support / sound_speed", 1, _positive),
  Key("domain", "float", (), "m", "world box xmin ymin zmin xmax ymax zmax that fluid may not leave (default: scene bounds)", 6, _domain),
  Key("xsph", "float", 0.0, "1", "XSPH factor: particles move with their velocity plus this share of the neighbours' kernel-weighted relative velocity (velocities themselves are not changed)", 1, _closed_unit),
)

SPONGE_SPEC = (
  Key("size", "float", None, "m", "half extents of the block (required unless shape is set)", 3, _positive),
  Key("shape", "str", "", "", "name of a geom or mesh asset giving the sponge's shape", 1),
  Key("spacing", "float", None, "m", "lattice spacing (required)", 1, _positive),
  Key("young", "float", 3e4, "Pa", "Young's modulus", 1, _positive),
  Key("poisson", "float", 0.2, "1", "Poisson ratio", 1, _poisson),
  Key("density", "float", 30.0, "kg/m^3", "bulk density of the dry sponge", 1, _positive),
  Key("porosity", "float", 0.9, "1", "pore volume fraction", 1, _open_unit),
  Key("permeability", "float", 1e-9, "m^2", "Darcy permeability", 1, _positive),
  Key("suction", "float", 800.0, "Pa", "capillary (pore) pressure", 1, _nonnegative),
  Key("saturation", "float", 0.0, "1", "initial pore saturation", 1, _closed_unit),
  Key("friction", "float", 1.0, "1", "sliding friction, combined with geom friction by max", 1, _nonnegative),
  Key("damping", "float", 0.0, "1/s", "deformation velocities relax to the rigid motion at this rate (momenta kept)", 1, _nonnegative),
  Key("iterations", "int", 8, "", "XPBD iterations per solve (below 8, the sponge solves more often instead: more substeps dry, more solves per water substep wet)", 1, _min_iter),
  Key("solves", "int", 0, "", "sponge solves per fluid substep in a scene with water (0: as many as its stress wave needs; fewer are cheaper and softer)", 1, _nonnegative),
  Key("pin", "str", "", "", "space-separated body names the sponge is pinned to", 1),
  Key("suction_radius", "float", 0.0, "m", "suction kernel support radius (0: the larger of the fluid's and twice the lattice spacing)", 1, _nonnegative),
  Key("sponge_contact", "str", "on", "", "off: its surface meets neither itself nor other sponges, and no solve searches its surface for such contacts (for a sponge that never folds onto itself or touches another)", 1, _on_off),
)

# Keys that every fluid block of a scene must share: the scene has one SPH material.
FLUID_SHARED_KEYS = ("spacing", "density", "viscosity", "smoothing", "surface_tension", "artificial_viscosity", "xsph")

FLUID_KEYS = tuple(k.name for k in FLUID_SPEC)
SPONGE_KEYS = tuple(k.name for k in SPONGE_SPEC)

PLUGIN_SPECS = {"mjsponge.fluid": FLUID_SPEC, "mjsponge.sponge": SPONGE_SPEC}

# Hard cap on particles (or nodes) per world, before device memory is consulted.
MAX_PER_WORLD = 4_000_000


class ConfigError(ValueError):
  """A bad plugin config in an MJCF file, naming the file, body and key."""

  def __init__(self, source: str, body: str, key: Optional[str], message: str):
    where = f"{source}: body '{body}'"
    if key:
      where += f", key '{key}'"
    super().__init__(f"{where}: {message}")
    self.source, self.body, self.key = source, body, key


def _parse_one(key: Key, text: str) -> Any:
  text = text.strip()
  if key.kind == "str":
    return text
  parts = text.split()
  if key.kind == "int":
    if len(parts) != 1:
      raise ValueError(f"expected one integer, got {len(parts)} values '{text}'")
    try:
      return int(parts[0])
    except ValueError:
      raise ValueError(f"'{text}' is not an integer") from None
  vals = []
  for p in parts:
    try:
      vals.append(float(p))
    except ValueError:
      raise ValueError(f"'{p}' is not a number") from None
  if len(vals) != key.count:
    raise ValueError(f"expected {key.count} number{'s' if key.count > 1 else ''}, got {len(vals)} in '{text}'")
  if not all(math.isfinite(v) for v in vals):
    raise ValueError(f"'{text}' is not finite")
  return vals[0] if key.count == 1 else tuple(vals)


def parse_config(plugin: str, raw: dict, source: str, body: str) -> dict:
  """Parses and validates one plugin instance's config strings into typed values.

  Returns a dict with every key of the plugin (defaults filled in).
  """
  spec = {k.name: k for k in PLUGIN_SPECS[plugin]}
  for name in raw:
    if name not in spec:
      raise ConfigError(source, body, name, f"unknown key for {plugin}; known keys: {', '.join(spec)}")
  out = {}
  for name, key in spec.items():
    if name in raw:
      try:
        val = _parse_one(key, raw[name])
      except ValueError as e:
        raise ConfigError(source, body, name, str(e)) from None
      if key.check is not None:
        msg = key.check(val)
        if msg:
          raise ConfigError(source, body, name, f"{msg} (got '{raw[name].strip()}')")
      out[name] = val
    else:
      out[name] = key.default
  return out


def require(cfg: dict, source: str, body: str, *names: str):
  for n in names:
    if cfg.get(n) is None:
      raise ConfigError(source, body, n, "is required")


def check_shared_material(blocks, source: str):
  """blocks: [(body name, config)] of every fluid block, in file order.

  Raises ConfigError naming the first block whose FLUID_SHARED_KEYS differ from the first
  block's (a missing required key is left to `require`).
  """
  if not blocks:
    return
  first_name, first = blocks[0]
  for name, cfg in blocks[1:]:
    for key in FLUID_SHARED_KEYS:
      a, b = first.get(key), cfg.get(key)
      if a is not None and b is not None and a != b:
        raise ConfigError(
          source, name, key, f"all fluid blocks share one material: '{first_name}' has {a}, this has {b}"
        )


def key_table(plugin: str) -> str:
  """Markdown table of a plugin's keys (used to keep the README honest)."""
  rows = ["| key | unit | default | meaning |", "|---|---|---|---|"]
  for k in PLUGIN_SPECS[plugin]:
    d = "required" if k.default is None else ("" if k.default in ((), "") else k.default)
    rows.append(f"| `{k.name}` | {k.unit} | {d} | {k.doc} |")
  return "\n".join(rows)
