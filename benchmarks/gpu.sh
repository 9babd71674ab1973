#!/usr/bin/env bash
# Every GPU measurement in one go (device tool or any CUDA machine), in priority order: the GPU
# tests (graph replay, CPU and GPU side by side, the fused solve), the sponge solve both ways, the
# robot with its sponge against MuJoCo Warp alone, rendering, the fluid. Results go to $OUT (default ./gpu_results), one JSON per
# benchmark and one log; a case that hangs is cut off by `timeout` so the others still run.
#   OUT=/tmp/res bash benchmarks/gpu.sh [tests|figure3|phases|kernels|ppo|sponge|robot|envs|render|fluid|ncu ...]
# Carry a kernel cache built by benchmarks/aot_cache.py and point WARP_CACHE_PATH at it to skip most
# compilation on the card.
# Limits per part in seconds: T_TESTS (TESTS_ARGS: pytest options, e.g. "-x"), T_SPONGE, T_ROBOT (ROBOT_ARGS, e.g. "--solve colors shared"), T_RENDER, T_ENVS (200, 150, 150, 150, 240; ENVS_ARGS, e.g. "--nworld 4096 --graph-only --baseline"),
# T_FLUID (200; FLUID_ARGS), T_NCU (240; NCU_SCENE, NCU_NWORLD, NCU_KERNELS: a regex, NCU_COUNT: launches profiled; NCU_ARGS, e.g. "--fused-block 96 --fused-regs 168"; Nsight Compute's details page, gzipped), T_PHASES (120; PHASES_ARGS), T_KERNELS (120; KERNELS_ARGS, e.g. "--solve fused colors"; KERNELS2_ARGS: a second kernels run), T_PPO (240; PPO_TASK, PPO_ENVS, PPO_ITERS), T_FIG3 (400; FIG3_ARGS passes options to figure3.py, e.g. "--sweeps worlds"; FIG3B_ARGS: a second figure3 run). At most eight files land in $OUT, as many as the device tool brings back.
set -u
export PYTHONUNBUFFERED=1
# CUBIN output, so a cache built without a card by benchmarks/aot_cache.py is found (Warp picks PTX
# when the driver is at least as new as its toolkit); a sitecustomize sets it in every Python.
site=$(mktemp -d)
trap 'rm -rf "$site"' EXIT
printf 'try:\n  import warp\n  warp.config.cuda_output = "cubin"\nexcept ImportError:\n  pass\n' > "$site/sitecustomize.py"
export PYTHONPATH="$site${PYTHONPATH:+:$PYTHONPATH}"
out=${OUT:-gpu_results}
mkdir -p "$out"
parts=${*:-tests sponge robot render fluid}
log="$out/gpu.log"
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee -a "$log"
for part in $parts; do
  echo "== $part $(date +%T)" | tee -a "$log"
  case $part in
    figure3) timeout ${T_FIG3:-400} python benchmarks/figure3.py ${FIG3_ARGS:-} --out "$out/figure3.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log"
      [ -z "${FIG3B_ARGS:-}" ] || timeout ${T_FIG3:-400} python benchmarks/figure3.py $FIG3B_ARGS --out "$out/figure3b.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log" ;;
    phases) timeout ${T_PHASES:-120} python benchmarks/phases.py ${PHASES_ARGS:-} --out "$out/phases.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log" ;;
    kernels) timeout ${T_KERNELS:-120} python benchmarks/kernels.py ${KERNELS_ARGS:-} --out "$out/kernels.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log"
      [ -z "${KERNELS2_ARGS:-}" ] || timeout ${T_KERNELS:-120} python benchmarks/kernels.py $KERNELS2_ARGS --out "$out/kernels2.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log" ;;
    ppo) timeout ${T_PPO:-240} python demos/train.py --task mjsponge/${PPO_TASK:-Lift-v0} --num-envs ${PPO_ENVS:-4096} --iterations ${PPO_ITERS:-200} --device cuda --save-every 100000 --out "$out/ppo" 2>&1 | grep -v "^Module" | tail -40 | tee -a "$log" ;;
    sponge) timeout ${T_SPONGE:-150} python benchmarks/sponge.py --solve fused colors --cases 1000x1 10000x1 100000x1 1000x256 1000x4096 --out "$out/sponge.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log" ;;
    envs) timeout ${T_ENVS:-240} python benchmarks/envs.py ${ENVS_ARGS:---nworld 1 64 1024 4096} --tasks Lift-v0 Squeeze-v0 --steps ${ENV_STEPS:-10} --out "$out/envs.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log" ;;
    robot) timeout ${T_ROBOT:-150} python benchmarks/robot.py ${ROBOT_ARGS:-} --out "$out/robot.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log" ;;
    render) timeout ${T_RENDER:-150} python benchmarks/render.py --cases render sim_render batch --out "$out/render.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log" ;;
    fluid) timeout ${T_FLUID:-200} python benchmarks/fluid.py ${FLUID_ARGS:---cases 8000x1 256000x1 1000000x1 4000x64} --out "$out/fluid.json" 2>&1 | tee -a "$out/modules.log" | grep -v "^Module" | tee -a "$log" ;;
    ncu) ncu=${NCU:-/usr/local/cuda/bin/ncu}; rep=$(mktemp -u /tmp/ncu_XXXX)  # the report is too large to bring back; its details page, gzipped
      timeout ${T_NCU:-240} $ncu --profile-from-start off --clock-control none --set full -k "regex:${NCU_KERNELS:-_solve_fused|fluid_forces|pore_forces}" \
        -c ${NCU_COUNT:-3} -o "$rep" python benchmarks/ncu_step.py --scene ${NCU_SCENE:-paper} --nworld ${NCU_NWORLD:-1} ${NCU_ARGS:-} 2>&1 | grep -v "^Module" | tail -20 | tee -a "$log"
      $ncu -i "$rep.ncu-rep" --page details 2>&1 | gzip > "$out/ncu_${NCU_SCENE:-paper}_${NCU_NWORLD:-1}.txt.gz" ;;
    tests) timeout ${T_TESTS:-200} python -m pytest -q -p no:cacheprovider tests/test_gpu.py ${TESTS_ARGS:-} 2>&1 | tail -30 | tee -a "$log" ;;
  esac
done
echo "== end $(date +%T); CUDA modules compiled here: $(grep -c "cuda.*(compiled)" "$out/modules.log" 2>/dev/null), from the cache: $(grep -c "cuda.*(cached)" "$out/modules.log" 2>/dev/null)" | tee -a "$log"
