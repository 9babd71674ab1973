#!/usr/bin/env bash
# Env steps/s of the squeeze task at 1, 2, 4 and 8 GPUs of one host, in one call: one torchrun job
# of benchmarks/multigpu.py per GPU count on the first N GPUs (CUDA_VISIBLE_DEVICES), weak scaling
# (NWORLD worlds per GPU). Writes $OUT/multigpu_<N>.json per count and $OUT/multigpu_summary.json
# with the scaling efficiency: rate(N) / (N x rate(1)).
#
#   OUT=/tmp/out bash benchmarks/multigpu.sh                          # an 8-GPU host
#   DEVICE=cpu NGPU_LIST="1 2" NWORLD=2 STEPS=3 SPACING=0.02 OUT=/tmp/mg bash benchmarks/multigpu.sh
#                                                                    # the CPU path (gloo ranks)
# On the lent device: source .devpack/b/stage.sh (warp, gymnasium, the kernel cache: device_pack.sh)
# first, then OUT=$OUT bash benchmarks/multigpu.sh.
# Variables: NGPU_LIST ("1 2 4 8"), NWORLD (4096 per GPU), STEPS (50), TASK (Squeeze-v0),
# DEVICE (cuda | cpu), SPACING (the scene's default), PYTHON (.venv/bin/python if present),
# RUN_TIMEOUT (s per count, 900). A count with fewer GPUs than asked is skipped, and says so.
set -euo pipefail
cd "$(dirname "$0")/.."

OUT=${OUT:?set OUT to the folder for the results}
NGPU_LIST=${NGPU_LIST:-"1 2 4 8"}
NWORLD=${NWORLD:-4096}
STEPS=${STEPS:-50}
TASK=${TASK:-Squeeze-v0}
DEVICE=${DEVICE:-cuda}
SPACING=${SPACING:-}
RUN_TIMEOUT=${RUN_TIMEOUT:-900}
if [[ -z "${PYTHON:-}" ]]; then
  if [[ -x .venv/bin/python ]]; then PYTHON=.venv/bin/python; else PYTHON=python; fi
fi
mkdir -p "$OUT"
: >"$OUT/multigpu.log"
# CUBIN output, so a kernel cache built without a card by benchmarks/aot_cache.py is found (as gpu.sh)
site=$(mktemp -d)
work=$(mktemp -d)
trap 'rm -rf "$site" "$work"' EXIT
printf 'try:\n  import warp\n  warp.config.cuda_output = "cubin"\nexcept ImportError:\n  pass\n' > "$site/sitecustomize.py"
export PYTHONPATH="$site${PYTHONPATH:+:$PYTHONPATH}"
# NVLink multicast stays off (NCCL, PyTorch, NVSHMEM): on the lent hosts a program using it can put
# the shared GPUs out of service
export NCCL_NVLS_ENABLE=0 TORCH_SYMM_MEM_DISABLE_MULTICAST=1 NVSHMEM_DISABLE_NVLS=1 OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} PYTHONUNBUFFERED=1

have=0
if [[ $DEVICE == cuda ]]; then
  have=$(nvidia-smi -L 2>/dev/null | grep -c '^GPU' || true)
  echo "GPUs: $have" >&2
  nvidia-smi -L >&2 || true
fi
extra=()
[[ -n $SPACING ]] && extra+=(--spacing "$SPACING")

for n in $NGPU_LIST; do
  if [[ $DEVICE == cuda ]]; then
    if (( n > have )); then
      echo "skipping $n GPUs: this host has $have" >&2
      continue
    fi
    visible=$(seq -s, 0 $((n - 1)))
  else
    visible=""
  fi
  echo "== $n rank(s) ${visible:+on GPUs $visible} ==" >&2
  CUDA_VISIBLE_DEVICES=$visible timeout "$RUN_TIMEOUT" "$PYTHON" -m torch.distributed.run --standalone \
    --nproc-per-node "$n" benchmarks/multigpu.py --task "$TASK" --nworld-per-rank "$NWORLD" --steps "$STEPS" \
    --device "$DEVICE" "${extra[@]}" --out "$OUT/multigpu_$n.json" >"$work/run.log" 2>&1 \
    || { echo "the $n-rank run failed:" >&2; grep -v "^Module" "$work/run.log" | tail -40 >&2; exit 1; }
  { echo "== $n rank(s)"; grep -v "^Module" "$work/run.log"; } >>"$OUT/multigpu.log"
  cat "$OUT/multigpu_$n.json" | tr -d '\n' >&2; echo >&2
done

"$PYTHON" - "$OUT" <<'EOF'
import json, pathlib, sys

out = pathlib.Path(sys.argv[1])
runs = sorted((json.loads(p.read_text()) for p in out.glob("multigpu_*.json") if p.stem.split("_")[1].isdigit()),
              key=lambda r: r["gpus"])
if not runs:
  sys.exit("no runs")
base = next((r for r in runs if r["gpus"] == 1), None)
rows = []
for r in runs:
  eff = None if base is None else r["env_steps_per_s"] / (r["gpus"] * base["env_steps_per_s"])
  rows.append({"gpus": r["gpus"], "nworld": r["nworld"], "env_steps_per_s": r["env_steps_per_s"],
               "scaling_efficiency": eff, "name": r["name"], "graph": r["graph"]})
  print(f"{r['gpus']} x {r['name']}: {r['nworld']} worlds, {r['env_steps_per_s']:.4g} env steps/s"
        + ("" if eff is None else f", efficiency {eff:.1%}"))
summary = {"task": runs[0]["task"], "nworld_per_rank": runs[0]["nworld_per_rank"], "steps": runs[0]["steps"],
           "scaling": "weak (fixed worlds per GPU); efficiency = rate(N) / (N x rate(1))", "runs": rows}
(out / "multigpu_summary.json").write_text(json.dumps(summary, indent=1))
EOF
