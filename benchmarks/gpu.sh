#!/usr/bin/env bash
# Every GPU measurement in one go (device tool or any CUDA machine): the sponge, render and fluid
# benchmarks, then the CUDA-graph tests. Results go to $OUT (default ./gpu_results), one JSON per
# benchmark and one log; a case that hangs is cut off by `timeout` so the others still run.
#   OUT=/tmp/res bash benchmarks/gpu.sh [sponge|render|fluid|tests ...]
# Limits per part in seconds: T_SPONGE, T_RENDER, T_TESTS (defaults 150, 150, 200), T_FLUID per case (100).
set -u
export PYTHONUNBUFFERED=1
out=${OUT:-gpu_results}
mkdir -p "$out"
parts=${*:-sponge render fluid tests}
log="$out/gpu.log"
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee -a "$log"
for part in $parts; do
  echo "== $part $(date +%T)" | tee -a "$log"
  case $part in
    sponge) timeout ${T_SPONGE:-150} python benchmarks/sponge.py --out "$out/sponge.json" 2>&1 | grep -v "^Module" | tee -a "$log" ;;
    render) timeout ${T_RENDER:-150} python benchmarks/render.py --cases render sim_render batch --out "$out/render.json" 2>&1 | grep -v "^Module" | tee -a "$log" ;;
    fluid)
      for c in 8000x1 4000x64 256000x1 1000000x1 64000x1; do
        timeout ${T_FLUID:-100} python benchmarks/fluid.py --cases "$c" --out "$out/fluid_$c.json" 2>&1 | grep -v "^Module" | tee -a "$log"
      done ;;
    tests) timeout ${T_TESTS:-200} python -m pytest -q -p no:cacheprovider tests/test_gpu.py 2>&1 | tail -30 | tee -a "$log" ;;
  esac
done
echo "== end $(date +%T)" | tee -a "$log"
