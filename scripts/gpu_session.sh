#!/usr/bin/env bash
# What one lent-GPU session measures, in a few calls (see the README, "Measured figures"):
#   bash scripts/gpu_session.sh OUT suite            # benchmark.perf.gpu_suite, every part
#   bash scripts/gpu_session.sh OUT throughput       # training throughput (step phases, env steps/s with
#                                                    # updates) and the learned backup's cost (Table 4.10)
#   bash scripts/gpu_session.sh OUT train MINUTES    # the official one_iiwa agent (4096 worlds)
#   bash scripts/gpu_session.sh OUT resume MINUTES   # go on from its last checkpoint
# after .gpu/pN/install.sh (warp, newton, mujoco, rsl-rl into /tmp/site) and with the CUDA kernels compiled ahead
# into .gpu_cache/kernels (python -m benchmark.perf.cuda_cache --cache .gpu_cache/kernels, then once more with
# --parts train: a second process, which is how the training command loads them). Logs and the run go to OUT.
set -u
OUT=$1
MODE=$2
MINUTES=${3:-4}
export PYTHONPATH=/tmp/site:$PWD GIT_PYTHON_REFRESH=quiet
mkdir -p "$OUT"
# ARMAR-6's description (PyPI `armar`, 150 MB with its visual meshes) travels as .gpu/armar: the URDF and the
# meshes it names, made by `python -m benchmark.perf.armar_subset .gpu/armar` here (a call carries 64 MiB).
[ -d .gpu/armar/armar ] && cp -r .gpu/armar/armar /tmp/site/
nvidia-smi -L > "$OUT/gpu.txt" 2>&1
RUN=runs/one_iiwa-single-braking-s0
if [ "$MODE" = throughput ]; then
  # training throughput: where a step's time goes (benchmark.perf.env_phases), then env steps/s with updates
  for w in 4096; do
    for v in "host" "device" "device --sampled"; do
      python -m benchmark.perf.env_phases --kernel-cache .gpu_cache/kernels --worlds $w --bookkeeping $v \
        --out "$OUT/phases-$w-${v// /}.json" 2>&1 | tee -a "$OUT/phases.log" | tail -n 12
    done
  done
  python -m benchmark.perf.gpu_suite --kernel-cache .gpu_cache/kernels --parts train,learned_backup --out "$OUT" \
    > "$OUT/gpu_train.log" 2>&1
  tail -n 30 "$OUT/gpu_train.log"
  exit 0
fi
if [ "$MODE" = suite ]; then
  python -m benchmark.perf.gpu_suite --kernel-cache .gpu_cache/kernels --out "$OUT" > "$OUT/gpu_suite.log" 2>&1
  tail -n 100 "$OUT/gpu_suite.log"
  exit 0
fi
FLAG=""
[ "$MODE" = resume ] && FLAG="--resume"
python -m benchmark.training --scene one_iiwa --targets single --shield braking --worlds 4096 --device cuda \
  --seed 0 --minutes "$MINUTES" --kernel-cache .gpu_cache/kernels --out "$RUN" $FLAG > "$OUT/train.log" 2>&1
tail -n 8 "$OUT/train.log"
mkdir -p "$OUT/$RUN" && cp -r "$RUN"/. "$OUT/$RUN"/
du -sh "$OUT"
