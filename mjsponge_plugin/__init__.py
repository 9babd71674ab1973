"""Loader for the mjsponge native MuJoCo plugin library.

This module is deliberately tiny and must never import :mod:`mjsponge` (which
pulls in Warp): it is the ``mujoco.plugins`` entry point that ``import mujoco``
calls as ``load()`` from the end of ``mujoco/__init__.py``. At that moment
``mujoco`` is only partially imported (it is in ``sys.modules`` and its
functions are bound, but ``import mujoco`` has not returned yet), which is
enough for :func:`mujoco.mj_loadPluginLibrary`.

The library registers the passive plugins ``mjsponge.sponge`` and
``mjsponge.fluid`` so that stock MuJoCo can compile MJCF scenes using them.
"""

import ctypes
import glob
import os
import sys
import threading

__all__ = ["PLUGIN_NAMES", "library_path", "is_registered", "load"]

PLUGIN_NAMES = ("mjsponge.sponge", "mjsponge.fluid")

if sys.platform == "win32":
  _LIBRARY_NAME = "mjsponge_plugin.dll"
elif sys.platform == "darwin":
  _LIBRARY_NAME = "libmjsponge_plugin.dylib"
else:
  _LIBRARY_NAME = "libmjsponge_plugin.so"

_lock = threading.RLock()
_libmujoco = None


def library_path() -> str:
  """Absolute path of the plugin shared library shipped in this package."""
  return os.path.join(os.path.dirname(os.path.abspath(__file__)), _LIBRARY_NAME)


def _mujoco_library():
  """ctypes handle on the libmujoco that the mujoco bindings already loaded."""
  global _libmujoco
  if _libmujoco is not None:
    return _libmujoco
  import mujoco  # pylint: disable=import-outside-toplevel

  mujoco_dir = os.path.dirname(os.path.abspath(mujoco.__file__))
  if sys.platform == "win32":
    patterns = ["mujoco.dll"]
  elif sys.platform == "darwin":
    patterns = ["libmujoco.*dylib"]
  else:
    patterns = ["libmujoco.so*"]
  mode = ctypes.DEFAULT_MODE
  # Only attach to an already-loaded copy: a second, fresh libmujoco would have
  # its own (empty) plugin table.
  mode |= getattr(os, "RTLD_NOLOAD", 0) | getattr(os, "RTLD_LAZY", 0)
  for pattern in patterns:
    for candidate in sorted(glob.glob(os.path.join(mujoco_dir, pattern))):
      try:
        lib = ctypes.CDLL(candidate, mode=mode)
      except OSError:
        continue
      lib.mjp_getPlugin.restype = ctypes.c_void_p
      lib.mjp_getPlugin.argtypes = [ctypes.c_char_p, ctypes.c_void_p]
      _libmujoco = lib
      return lib
  return None


def _registered_by_compile(name: str) -> bool:
  import mujoco  # pylint: disable=import-outside-toplevel

  xml = f'<mujoco><extension><plugin plugin="{name}"/></extension></mujoco>'
  try:
    mujoco.MjModel.from_xml_string(xml)
  except ValueError:
    return False
  return True


def is_registered(name: str = PLUGIN_NAMES[0]) -> bool:
  """Whether MuJoCo's global plugin table holds ``name`` (default: the sponge)."""
  lib = _mujoco_library()
  if lib is not None:
    return bool(lib.mjp_getPlugin(name.encode(), None))
  return _registered_by_compile(name)


def load() -> str:
  """Register the mjsponge plugins with MuJoCo (idempotent); return the library path."""
  import mujoco  # pylint: disable=import-outside-toplevel

  path = library_path()
  with _lock:
    if all(is_registered(name) for name in PLUGIN_NAMES):
      return path
    if not os.path.isfile(path):
      raise FileNotFoundError(
          f"mjsponge plugin library not found at {path}; reinstall mjsponge "
          '(pip install -e ".[test]" or pip install .) to build it'
      )
    mujoco.mj_loadPluginLibrary(path)
    missing = [name for name in PLUGIN_NAMES if not is_registered(name)]
    if missing:
      raise RuntimeError(f"loading {path} did not register {missing}")
  return path
