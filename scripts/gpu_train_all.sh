#!/usr/bin/env bash
# One lent-GPU call of training: the Table 4.3 rows below the thesis, Table 4.4's two trainings under dynamic
# fidelity (without collision avoidance, and behind the braking shield) and Table 5.1's risk-shield agents, all at
# once for MINUTES, then the runs packed under OUT (scripts/gpu_pack_runs.sh):
#   bash scripts/gpu_train_all.sh OUT MINUTES [--resume]
set -u
OUT=$1
MINUTES=$2
FLAG=${3:-}
LOGS=runs/gpu/logs/$(date -u +%H%M%S)
mkdir -p "$LOGS"
nvidia-smi -L > "$LOGS/gpu.txt" 2>&1
CONFIGS="two_iiwas:alternating three_iiwas:alternating armar6:single armar6:alternating armar6:simultaneous
armar6:simultaneous:kinematic:dynamic armar6:simultaneous:braking:dynamic" \
  bash scripts/gpu_train_table43.sh "$LOGS/t43" "$MINUTES" $FLAG > "$LOGS/t43.txt" 2>&1 &
# TABLE51=0 leaves Table 5.1 out (while the risk networks and their thresholds are being made anew)
[ "${TABLE51:-1}" = 1 ] && bash scripts/gpu_train_table51.sh "$LOGS/t51" "$MINUTES" $FLAG > "$LOGS/t51.txt" 2>&1 &
wait
nvidia-smi --query-gpu=name,memory.used --format=csv >> "$LOGS/gpu.txt" 2>&1
cat "$LOGS/t43.txt" "$LOGS/t51.txt" 2>/dev/null
bash scripts/gpu_pack_runs.sh "$OUT"
