"""Reading mjsponge plugin instances out of an MJCF file through MjSpec.

MuJoCo Warp refuses body plugins, so the instances are read, validated and
removed from the spec before it is compiled for MuJoCo Warp.
"""

from __future__ import annotations

import dataclasses
import os
import re

import mujoco

from .config import PLUGIN_SPECS, ConfigError, check_shared_material, parse_config

OUR_PLUGINS = tuple(PLUGIN_SPECS)


@dataclasses.dataclass
class Instance:
  plugin: str  # "mjsponge.fluid" or "mjsponge.sponge"
  body: str  # name of the body carrying it
  config: dict  # typed, validated values (defaults filled in)


def ensure_plugin_registered():
  """Loads the native plugin library, so that MjSpec parses mjsponge's <plugin> elements."""
  import mjsponge_plugin  # pylint: disable=import-outside-toplevel

  try:
    mjsponge_plugin.load()
  except OSError as e:
    raise RuntimeError(
      f"mjsponge: the native MuJoCo plugin library could not be loaded ({e}). "
      "Reinstall the package so that it is rebuilt: pip install -e ."
    ) from None
  if not mjsponge_plugin.is_registered():
    raise RuntimeError(
      "mjsponge: the plugins mjsponge.sponge and mjsponge.fluid are not registered with MuJoCo; "
      "reinstall the package (pip install -e .) so that its library is built"
    )


def _body_at_line(text: str, line: int) -> str:
  """Name of the innermost <body> open before `line` (1-based) in the XML text."""
  name = "?"
  depth_names = []
  for m in re.finditer(r"<(/?)body\b([^>]*?)(/?)>", "\n".join(text.splitlines()[:line])):
    closing, attrs, selfclosing = m.group(1), m.group(2), m.group(3)
    if closing:
      if depth_names:
        depth_names.pop()
    elif not selfclosing:
      nm = re.search(r'\bname\s*=\s*"([^"]*)"', attrs)
      depth_names.append(nm.group(1) if nm else "(unnamed)")
  if depth_names:
    name = depth_names[-1]
  return name


def load_spec(scene):
  """Returns (spec, source name, xml text) for a path, XML text or MjSpec (copied, not changed)."""
  ensure_plugin_registered()
  if isinstance(scene, mujoco.MjSpec):
    source = f"<MjSpec '{scene.modelname}'>"
    return scene.copy(), source, ""
  path_or_xml = os.fspath(scene)
  is_xml = path_or_xml.lstrip().startswith("<")
  if is_xml:
    source, text = "<xml string>", path_or_xml
  else:
    source = str(path_or_xml)
    if not os.path.isfile(source):
      raise FileNotFoundError(f"mjsponge: no such MJCF file: {source}")
    with open(source, encoding="utf-8") as f:
      text = f.read()
  try:
    spec = mujoco.MjSpec.from_string(text) if is_xml else mujoco.MjSpec.from_file(source)
  except ValueError as e:
    msg = str(e)
    key = re.search(r"unrecognized attribute '?plugin:([A-Za-z0-9_]+)", msg)
    line = re.search(r"line (\d+)", msg)
    body = _body_at_line(text, int(line.group(1))) if line else "?"
    if key:
      raise ConfigError(source, body, key.group(1), f"unknown key (MuJoCo: {msg.strip()})") from None
    raise ValueError(f"{source}: {msg.strip()}" + (f" (in body '{body}')" if line else "")) from None
  return spec, source, text


def extract_instances(spec: mujoco.MjSpec, source: str) -> list:
  """Reads, validates and removes every mjsponge plugin instance from the spec."""
  instances = {p.name: p for p in spec.plugins if p.name}
  found = []
  for body in spec.bodies:
    bp = body.plugin
    if not bp.active:
      continue
    plugin = bp.plugin_name
    if not plugin:  # <plugin instance="...">: the config lives on the instance
      # (reading bp.config here crashes the mujoco 4.0.1 bindings: never touch it)
      if bp.name not in instances:
        continue
      plugin = instances[bp.name].plugin_name
      if plugin not in OUR_PLUGINS:
        continue
      raw = dict(instances[bp.name].config or {})
    elif plugin in OUR_PLUGINS:
      raw = dict(bp.config or {})
    else:
      continue
    if not body.name:
      raise ConfigError(source, "(unnamed)", None, f"a body carrying {plugin} needs a name")
    found.append(Instance(plugin, body.name, parse_config(plugin, raw, source, body.name)))
    bp.active = False
  # the <extension> declarations show up as unnamed, inactive entries
  for p in list(spec.plugins):
    if p.plugin_name in OUR_PLUGINS or not (p.plugin_name or p.active):
      spec.delete(p)
  names = [i.body for i in found]
  if len(set(names)) != len(names):
    raise ConfigError(source, names[0], None, "one body carries more than one mjsponge plugin")
  # checked here too (not only when the fluid is built) so that the error comes before any device work
  check_shared_material([(i.body, i.config) for i in found if i.plugin == "mjsponge.fluid"], source)
  return found


def check_options(spec: mujoco.MjSpec, source: str):
  if spec.option.integrator == mujoco.mjtIntegrator.mjINT_RK4:
    raise ValueError(
      f"{source}: <option integrator=\"RK4\"> is not supported by mjsponge (MuJoCo Warp's step2 would silently "
      "integrate with Euler); use Euler, implicitfast or implicit"
    )
