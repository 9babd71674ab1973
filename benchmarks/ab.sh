#!/usr/bin/env bash
# The GPU benchmarks of the working tree against a baseline copy of the package, in one run on one
# card, each part run for the tree and then for the baseline so that the two meet the same machine:
#   git archive <commit> mjsponge | tar -x -C .baseline      # the baseline's package
#   OUT=/tmp/res bash benchmarks/ab.sh .baseline kernels figure3 robot fluid envs
# The baseline is imported ahead of the tree (PYTHONPATH); the benchmark scripts are the tree's.
# Results: $OUT/new/*.json, $OUT/base/*.json and $OUT/ab.log. Per-part limits and options as in
# gpu.sh (T_KERNELS, KERNELS_ARGS, T_FIG3, FIG3_ARGS, T_ROBOT, ROBOT_ARGS, T_ENVS, ENVS_ARGS,
# T_FLUID, FLUID_ARGS); Warp's SPH example runs with the tree's fluid part only.
set -u
export PYTHONUNBUFFERED=1
base=$(cd "${1:?usage: ab.sh BASELINE_DIR PART...}" && pwd)
shift
site=$(mktemp -d)
trap 'rm -rf "$site"' EXIT
printf 'try:\n  import warp\n  warp.config.cuda_output = "cubin"\nexcept ImportError:\n  pass\n' > "$site/sitecustomize.py"
out=${OUT:-ab_results}
mkdir -p "$out/new" "$out/base"
log="$out/ab.log"
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee -a "$log"
run() {  # which part
  local dir=$out/$1 path="$site:${PYTHONPATH:-}"
  [ "$1" = base ] && path="$site:$base:${PYTHONPATH:-}"
  local extra=""
  [ "$1" = base ] && [ "$2" = fluid ] && extra="--no-warp-example"
  echo "== $2 ($1) $(date +%T)" | tee -a "$log"
  case $2 in
    kernels) PYTHONPATH=$path timeout ${T_KERNELS:-120} python benchmarks/kernels.py ${KERNELS_ARGS:-} --out "$dir/kernels.json" ;;
    figure3) PYTHONPATH=$path timeout ${T_FIG3:-200} python benchmarks/figure3.py ${FIG3_ARGS:-} --out "$dir/figure3.json" ;;
    robot) PYTHONPATH=$path timeout ${T_ROBOT:-120} python benchmarks/robot.py ${ROBOT_ARGS:-} --out "$dir/robot.json" ;;
    fluid) PYTHONPATH=$path timeout ${T_FLUID:-200} python benchmarks/fluid.py ${FLUID_ARGS:-} $extra --out "$dir/fluid.json" ;;
    envs) PYTHONPATH=$path timeout ${T_ENVS:-200} python benchmarks/envs.py ${ENVS_ARGS:---nworld 4096 --graph-only} --out "$dir/envs.json" ;;
    phases) PYTHONPATH=$path timeout ${T_PHASES:-120} python benchmarks/phases.py ${PHASES_ARGS:-} --out "$dir/phases.json" ;;
  esac 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log"
}
for part in "$@"; do
  run new "$part"
  run base "$part"
done
echo "== end $(date +%T); CUDA modules compiled here: $(grep -c "cuda.*(compiled)" "$out/modules.log" 2>/dev/null), from the cache: $(grep -c "cuda.*(cached)" "$out/modules.log" 2>/dev/null)" | tee -a "$log"
