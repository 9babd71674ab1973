#!/usr/bin/env bash
# The GPU benchmarks of the working tree against a baseline copy of the package, in one run on one
# card, each part run for the tree and then for the baseline so that the two meet the same machine:
#   git archive <commit> mjsponge models | tar -x -C .baseline      # the baseline's package
#   OUT=/tmp/res bash benchmarks/ab.sh .baseline kernels figure3 robot fluid envs
# Each part is gpu.sh's (its limits and options: T_KERNELS, KERNELS_ARGS, FIG3_ARGS, ROBOT_ARGS,
# ENVS_ARGS, FLUID_ARGS, ...), with the baseline imported ahead of the tree (PYTHONPATH); the
# benchmark scripts are the tree's. Warp's SPH example runs with the tree's fluid part only.
# Results: $OUT/new and $OUT/base, each with gpu.sh's JSON files and log.
set -u
base=$(cd "${1:?usage: ab.sh BASELINE_DIR PART...}" && pwd)
shift
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
out=${OUT:-ab_results}
fluid_default="--cases 8000x1 256000x1 1000000x1 4000x64"
for part in "$@"; do
  OUT=$out/new bash "$here/gpu.sh" "$part"
  OUT=$out/base PYTHONPATH="$base${PYTHONPATH:+:$PYTHONPATH}" FLUID_ARGS="${FLUID_ARGS:-$fluid_default} --no-warp-example" \
    bash "$here/gpu.sh" "$part"
done
