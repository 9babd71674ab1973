#!/usr/bin/env bash
# Packs what the GPU machine lacks into three carries of the device tool: warp-lang unpacked and
# xz-compressed (the wheel's zip deflate leaves warp.so at ~100 MB; xz gets it smaller) in a and b,
# the other wheels staged by ../shared/device/wheels.sh in b, and a Warp kernel cache built here by
# benchmarks/aot_cache.py (CPU objects and sm_90 CUBINs) in c, so the card compiles almost nothing.
# c is small, so the call that runs the benchmarks carries it with the plugin and a baseline.
#
#   bash ../shared/device/wheels.sh gymnasium farama-notifications   # once: .devwheels/
#   WARP_CACHE_PATH=/tmp/gpucache python benchmarks/aot_cache.py     # after kernel changes
#   bash benchmarks/device_pack.sh /tmp/gpucache                     # .devpack/a, b and c
# Then, back to back on the device (the machine stays warm ~30 s between calls):
#   carry [".devpack/a"]  command: bash .devpack/a/stage.sh
#   carry [".devpack/b"]  command: bash .devpack/b/stage.sh
#   carry [".devpack/c", "mjsponge_plugin/libmjsponge_plugin.so"]   (and ".baseline" for ab.sh)
#         command: source .devpack/c/stage.sh && OUT=$OUT bash benchmarks/gpu.sh tests sponge render
# (Two parts, as until 2026-12-22, left 66 KB under the limit with the tree as it grew, and a call
# was refused.)
# stage.sh leaves PYTHONPATH=/tmp/site:$PWD and WARP_CACHE_PATH=/tmp/wpcache set when sourced.
set -euo pipefail
cache=${1:?usage: device_pack.sh KERNEL_CACHE_DIR [WARP_TAR_XZ]}
root=$(git rev-parse --show-toplevel)
cd "$root"
grep -qx '/.devpack/' .git/info/exclude 2>/dev/null || echo '/.devpack/' >> .git/info/exclude
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if [ -n "${2:-}" ]; then  # an earlier run's warp.tar.xz (compressing takes minutes)
  cp "$2" "$work/warp.tar.xz"
else
  cat .devwheels/p1/chunk.00 .devwheels/p2/chunk.01 .devwheels/p3/chunk.02 > "$work/warp_lang-1.20.1-py3-none-manylinux_2_28_x86_64.whl"
  python3 -m pip install -q --no-deps --no-compile --target "$work/site" "$work"/warp_lang-*.whl
  tar -C "$work/site" -cf - warp warp_lang-1.20.1.dist-info | xz -6 -T0 > "$work/warp.tar.xz"
fi
(cd "$cache" && find . -type f \( -name "*.meta" -o -name "*.o" -o -name "*.cubin" -o -path "*/lto/*" \) \
  | tar -cf - -T - | xz -9 -T0) > "$work/kernels.tar.xz"
rm -rf .devpack; mkdir -p .devpack/a .devpack/b .devpack/c
split -b 60000000 -d -a 1 "$work/warp.tar.xz" "$work/warp.tar.xz."
[ ! -e "$work/warp.tar.xz.2" ] || { echo "warp does not fit two carries" >&2; exit 1; }
mv "$work/warp.tar.xz.0" .devpack/a/
mv "$work/warp.tar.xz.1" .devpack/b/
mv "$work/kernels.tar.xz" .devpack/c/
# MuJoCo Studio, GLFW and PyOpenGL serve MuJoCo's own viewer and OpenGL renderer, which the GPU run
# does not use; leaving them out makes room for warp's second part.
# pytest, pluggy, iniconfig, typing-extensions and cloudpickle are in the card's image already.
for f in .devwheels/p3/*.whl; do
  case $(basename "$f") in
    warp_lang*|mujoco_studio*|glfw*|pyopengl*|pytest*|pluggy*|iniconfig*|typing_extensions*|cloudpickle*) ;;
    *) cp "$f" .devpack/b/ ;;
  esac
done
for p in a b c; do
  cat > ".devpack/$p/stage.sh" <<'STAGE'
# Copies this part to /tmp/devpack; once all three are there, installs into /tmp/site and unpacks the
# kernel cache into /tmp/wpcache. Source it to keep PYTHONPATH and WARP_CACHE_PATH.
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
mkdir -p /tmp/devpack && cp "$here"/* /tmp/devpack/
# untar ARCHIVE|- DIR, xz-compressed, in Python (the image may lack xz)
untar='import sys, tarfile
src = sys.argv[1]
tf = tarfile.open(fileobj=sys.stdin.buffer, mode="r|xz") if src == "-" else tarfile.open(src)
tf.extractall(sys.argv[2], **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))'
if [ -e /tmp/devpack/warp.tar.xz.0 ] && [ -e /tmp/devpack/warp.tar.xz.1 ] && [ -e /tmp/devpack/kernels.tar.xz ] && [ ! -e /tmp/site/.done ]; then
  if (
    set -e
    mkdir -p /tmp/site /tmp/wpcache
    cat /tmp/devpack/warp.tar.xz.0 /tmp/devpack/warp.tar.xz.1 | python3 -c "$untar" - /tmp/site
    python3 -c "$untar" /tmp/devpack/kernels.tar.xz /tmp/wpcache
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site /tmp/devpack/*.whl
  ); then
    touch /tmp/site/.done
  else
    echo "staging failed" >&2
  fi
fi
if [ -e /tmp/site/.done ]; then
  export PYTHONPATH=/tmp/site:$PWD WARP_CACHE_PATH=/tmp/wpcache
  echo "staged: PYTHONPATH=$PYTHONPATH WARP_CACHE_PATH=$WARP_CACHE_PATH"
else
  echo "part $(basename "$here") copied; not installed (all three parts needed, or staging failed)"
fi
STAGE
done
du -sb .devpack/a .devpack/b .devpack/c
# each call carries one part beside the tracked tree (and, with c, the plugin's .so): all of it
# must stay within the device tool's 64 MiB
tree=$(git ls-files -z | xargs -0 du -cb 2>/dev/null | tail -1 | cut -f1)
so=$(du -cb mjsponge_plugin/*.so 2>/dev/null | tail -1 | cut -f1)
for p in a b c; do
  extra=0; [ $p = c ] && extra=${so:-0}
  total=$(( $(du -sb .devpack/$p | cut -f1) + tree + extra ))
  if [ $total -gt $((64 * 1024 * 1024)) ]; then
    echo "part $p with the tree is $total bytes, over the device tool's 64 MiB" >&2; exit 1
  fi
  echo "part $p with the tree: $total bytes of $((64 * 1024 * 1024))"
done
