"""Build hook for mjsponge: compiles the native MuJoCo plugin library.

All project metadata lives in pyproject.toml. This file only adds a build_ext
that turns plugin/mjsponge_plugin.c into a plain C shared library (no Python
symbols, no libpython) linked against the mujoco wheel's libmujoco, and puts it
into the mjsponge_plugin package as libmjsponge_plugin.so (.dylib / .dll).
"""

import glob
import importlib.util
import os
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

PLUGIN_EXT = "mjsponge_plugin.libmjsponge_plugin"


def _mujoco_dir() -> str:
  """Directory of the installed mujoco package (found without importing it)."""
  override = os.environ.get("MJSPONGE_MUJOCO_DIR")
  if override:
    return override
  spec = importlib.util.find_spec("mujoco")
  if spec is None or not spec.submodule_search_locations:
    raise RuntimeError("mjsponge needs mujoco installed at build time (pip install mujoco==4.0.1)")
  return list(spec.submodule_search_locations)[0]


def _libmujoco(mujoco_dir: str) -> str:
  if sys.platform == "win32":
    patterns = ["mujoco.lib"]
  elif sys.platform == "darwin":
    patterns = ["libmujoco.*dylib"]
  else:
    patterns = ["libmujoco.so.*", "libmujoco.so"]
  for pattern in patterns:
    found = sorted(glob.glob(os.path.join(mujoco_dir, pattern)))
    if found:
      return found[0]
  raise RuntimeError(f"no libmujoco found in {mujoco_dir}")


class BuildExt(build_ext):
  """build_ext that links the plugin as a plain C library instead of a Python module."""

  def get_ext_filename(self, fullname):
    # Called both with the dotted full name and with its last component only.
    if fullname in (PLUGIN_EXT, PLUGIN_EXT.rsplit(".", 1)[1]):
      *package, name = fullname.split(".")
      if sys.platform == "win32":
        filename = name[len("lib"):] + ".dll"
      elif sys.platform == "darwin":
        filename = name + ".dylib"
      else:
        filename = name + ".so"
      return os.path.join(*package, filename)
    return super().get_ext_filename(fullname)

  def build_extension(self, ext):
    if ext.name != PLUGIN_EXT:
      return super().build_extension(ext)

    mujoco_dir = _mujoco_dir()
    include_dir = os.path.join(mujoco_dir, "include")
    if not os.path.isfile(os.path.join(include_dir, "mujoco", "mjplugin.h")):
      raise RuntimeError(f"mujoco headers not found under {include_dir}")
    libmujoco = _libmujoco(mujoco_dir)

    compile_args = []
    link_args = []
    if sys.platform == "win32":
      compile_args = ["/O2"]
    else:
      compile_args = ["-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-Wall"]
      if sys.platform == "darwin":
        link_args = ["-Wl,-rpath,@loader_path/../mujoco"]
      else:
        # Installed next to mujoco in site-packages: $ORIGIN/../mujoco finds its
        # libmujoco. Otherwise (editable installs) the soname resolves to the
        # libmujoco that the mujoco bindings loaded before calling
        # mj_loadPluginLibrary.
        link_args = ["-Wl,-rpath,$ORIGIN/../mujoco", "-Wl,--no-undefined"]

    objects = self.compiler.compile(
        ext.sources,
        output_dir=self.build_temp,
        include_dirs=[include_dir],
        extra_postargs=compile_args,
        debug=self.debug,
    )
    output = self.get_ext_fullpath(ext.name)
    os.makedirs(os.path.dirname(output), exist_ok=True)
    linker_so = getattr(self.compiler, "linker_so", None)
    if sys.platform.startswith("linux") and linker_so:
      # Drop Python's LDSHARED extras (-L/-rpath to libpython): this is a plain C library.
      self.compiler.linker_so = [linker_so[0], "-shared"]
    self.compiler.link_shared_object(
        objects + [libmujoco],
        output,
        extra_postargs=link_args,
        target_lang="c",
        debug=self.debug,
    )


setup(
    ext_modules=[Extension(PLUGIN_EXT, sources=["plugin/mjsponge_plugin.c"])],
    cmdclass={"build_ext": BuildExt},
)
