#!/usr/bin/env bash
# Everything one lent-GPU session measures, in one call (see ../README "Measured figures"):
#   bash benchmark/perf/gpu_session.sh OUT [train-minutes] [resume]
# after .gpu/pN/install.sh (warp, newton, mujoco, rsl-rl into /tmp/site) and with the CUDA kernels compiled ahead
# into .gpu_cache/kernels (python -m benchmark.perf.cuda_cache --cache .gpu_cache/kernels; then --parts train in a
# second process, which is how the training command loads them). Logs and the training run go to OUT.
set -u
OUT=$1
MINUTES=${2:-4}
RESUME=${3:-}
export PYTHONPATH=/tmp/site:$PWD GIT_PYTHON_REFRESH=quiet
mkdir -p "$OUT"
nvidia-smi -L > "$OUT/gpu.txt" 2>&1
RUN=runs/one_iiwa-single-braking-s0
if [ -z "$RESUME" ]; then
  python -m benchmark.perf.gpu_suite --kernel-cache .gpu_cache/kernels --out "$OUT" > "$OUT/gpu_suite.log" 2>&1
  tail -n 80 "$OUT/gpu_suite.log"
  FLAG=""
else
  FLAG="--resume"
fi
python -m benchmark.training --scene one_iiwa --targets single --shield braking --worlds 4096 --device cuda \
  --seed 0 --minutes "$MINUTES" --kernel-cache .gpu_cache/kernels --out "$RUN" $FLAG > "$OUT/train.log" 2>&1
tail -n 5 "$OUT/train.log"
mkdir -p "$OUT/$RUN" && cp -r "$RUN"/. "$OUT/$RUN"/
du -sh "$OUT"
