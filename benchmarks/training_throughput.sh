#!/bin/bash
# Training throughput, JAX vs SB3 (docs/benchmarks.md, "Training throughput: JAX vs SB3").
# One bench run per row; each backend on one core (--workers 1). JSON results go to
# benchmarks/results/training/. Usage: bash benchmarks/training_throughput.sh [rows|parity|all]
set -e
cd "$(dirname "$0")/results/training"
what=${1:-all}
if [ "$what" = rows ] || [ "$what" = all ]; then
  for row in "ppo 20480" "sac 8000" "ddpg 8000"; do
    set -- $row
    nice flexdis bench training --algo $1 --seeds 50 --steps $2 --sb3-seeds 2 --workers 1 --json bench_w1_$1.json
  done
fi
if [ "$what" = parity ] || [ "$what" = all ]; then
  for row in "sac 8000" "ddpg 8000" "ppo 20480"; do
    set -- $row
    nice flexdis bench training --algo $1 --seeds 8 --steps $2 --workers 1 --json parity_$1.json
  done
fi
