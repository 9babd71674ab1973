"""Putting sponges, water and bowls into any `mujoco.MjSpec`, a robot scene of your own for example.

    spec = mujoco.MjSpec.from_file("my_robot.xml")
    mjsponge.scene.add_sponge(spec, "sponge", pos=(0.5, 0, 0.42), size=(0.04, 0.03, 0.02), spacing=0.01)
    mjsponge.scene.add_bowl(spec, "bowl", pos=(0.3, 0.2, 0.4), half=(0.06, 0.06), height=0.05)
    mjsponge.scene.add_water(spec, "puddle", pos=(0.3, 0.2, 0.41), size=(0.05, 0.05, 0.005), spacing=0.01)
    sim = mjsponge.load(spec)

The keys are the MJCF keys (README, "Config keys"), in their units; numbers, sequences of numbers
and strings are accepted. They are checked at once: a bad one raises `ConfigError` naming the
body and the key. The mujoco 4.0.1 bindings crash when a plugin's config is set on a spec body
directly, so each block is parsed from MJCF text and attached, which MuJoCo supports.
"""

from __future__ import annotations

from typing import Optional, Sequence

import mujoco
import numpy as np

from . import mjcf
from .config import parse_config

SPONGE, FLUID = "mjsponge.sponge", "mjsponge.fluid"


def _text(value) -> str:
  if isinstance(value, str):
    return value
  if np.ndim(value) == 0:
    return repr(float(value)) if not isinstance(value, (int, np.integer)) or isinstance(value, bool) else str(int(value))
  return " ".join(repr(float(v)) for v in np.ravel(value))


def _escape(s: str) -> str:
  return s.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")


def _attach_block(spec: mujoco.MjSpec, plugin: str, name: str, pos, quat, parent: Optional[str], keys: dict):
  raw = {k: _text(v) for k, v in keys.items()}
  parse_config(plugin, raw, "<MjSpec>", name)  # the MJCF checks, before anything is added
  if any(b.name == name for b in spec.bodies):
    raise ValueError(f"the spec already has a body named '{name}'")
  cfg = "".join(f'<config key="{k}" value="{_escape(v)}"/>' for k, v in raw.items())
  mjcf.ensure_plugin_registered()  # MjSpec refuses plugins it does not know
  child = mujoco.MjSpec.from_string(
    f'<mujoco><extension><plugin plugin="{plugin}"/></extension><worldbody>'
    f'<body name="b"><plugin plugin="{plugin}">{cfg}</plugin></body></worldbody></mujoco>'
  )
  host = spec.worldbody if parent is None else spec.body(parent)
  if host is None:
    raise ValueError(f"the spec has no body named '{parent}'")
  frame = host.add_frame(pos=list(map(float, pos)), quat=list(map(float, quat)))
  # a prefix keeps MuJoCo from warning about an empty one; the body then takes its own name
  spec.attach(child, frame=frame, prefix=f"{name}/")
  body = spec.body(f"{name}/b")
  body.name = name
  return body


def add_sponge(spec: mujoco.MjSpec, name: str, pos: Sequence[float], quat: Sequence[float] = (1, 0, 0, 0),
               parent: Optional[str] = None, **keys):
  """Adds a sponge on a new body `name` at `pos` (m, in `parent`'s frame, default the world).

  keys: the sponge's MJCF keys, e.g. size=(0.04, 0.03, 0.02), spacing=0.01, young=3e4. Returns
  the new `mujoco.MjsBody`. A free sponge needs no joint: mjsponge moves its nodes.
  """
  return _attach_block(spec, SPONGE, name, pos, quat, parent, keys)


def add_water(spec: mujoco.MjSpec, name: str, pos: Sequence[float], size: Sequence[float],
              quat: Sequence[float] = (1, 0, 0, 0), parent: Optional[str] = None, **keys):
  """Adds a block of water of half extents `size` (m) centred at `pos`; a puddle is a thin one.

  keys: the fluid's MJCF keys; `spacing` is required. Every block of a scene shares one material.
  """
  return _attach_block(spec, FLUID, name, pos, quat, parent, dict(size=size, **keys))


def add_bowl(spec: mujoco.MjSpec, name: str, pos: Sequence[float], half: Sequence[float] = (0.06, 0.06),
             height: float = 0.05, wall: float = 0.005, rgba: Sequence[float] = (0.85, 0.85, 0.9, 0.5),
             parent: Optional[str] = None):
  """Adds an open square bowl: a floor and four walls of thickness `wall` (m) around an inside of
  half extents `half` (m) and `height` (m), its floor's top at `pos`. A site `<name>` fills the
  inside, so that `Simulation.water_in_site(name)` measures the water it holds.
  Returns the new (static) `mujoco.MjsBody`."""
  hx, hy = (float(v) for v in half)
  t, h = float(wall), float(height)
  host = spec.worldbody if parent is None else spec.body(parent)
  if host is None:
    raise ValueError(f"the spec has no body named '{parent}'")
  if any(b.name == name for b in spec.bodies):
    raise ValueError(f"the spec already has a body named '{name}'")
  body = host.add_body(name=name, pos=list(map(float, pos)))
  box = mujoco.mjtGeom.mjGEOM_BOX
  body.add_geom(name=f"{name}_floor", type=box, pos=[0, 0, -t / 2], size=[hx + 2 * t, hy + 2 * t, t / 2], rgba=list(rgba))
  for k, (x, y, sx, sy) in enumerate(((-(hx + t), 0, t, hy + 2 * t), (hx + t, 0, t, hy + 2 * t),
                                      (0, -(hy + t), hx + 2 * t, t), (0, hy + t, hx + 2 * t, t))):
    body.add_geom(name=f"{name}_wall{k}", type=box, pos=[x, y, h / 2], size=[sx, sy, h / 2], rgba=list(rgba))
  body.add_site(name=name, type=box, pos=[0, 0, h / 2], size=[hx, hy, h / 2], rgba=[0, 0, 0, 0])
  return body
