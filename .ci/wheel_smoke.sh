#!/usr/bin/env bash
# The built wheel, installed outside the source tree and without torch, runs the main
# commands (issue: `pip install .` once left the configs out and nothing ran).
#
#   .ci/wheel_smoke.sh            build the wheel, install it with [jax,mujoco,tune], run the commands
#   KEEP=1 .ci/wheel_smoke.sh     keep the scratch folder (printed) for a look
#
# About two minutes on 2 cores with a warm pip cache; tiny step counts, it checks that things
# run and write their files, not what they learn.
set -euo pipefail
src="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-python3}"
work="$(mktemp -d "${TMPDIR:-/tmp}/flexdis-wheel.XXXXXX")"
[ "${KEEP:-0}" = 1 ] && echo "wheel smoke: scratch folder $work" || trap 'rm -rf "$work"' EXIT

step() { echo "wheel smoke: $*"; }
step "building the wheel"
"$python" -m pip wheel -q --no-deps -w "$work/dist" "$src"
wheel="$(ls "$work"/dist/flexdisassembly-*.whl)"
"$python" -m venv "$work/venv"
. "$work/venv/bin/activate"
step "installing $(basename "$wheel")[jax,mujoco,tune] (no torch)"
python -m pip install -q -c "$src/constraints.txt" "$wheel[jax,mujoco,tune]"
cd "$work"   # nothing of the source tree is importable from here
python - <<'EOF'
import importlib.util, pathlib, flexdisassembly
assert importlib.util.find_spec("torch") is None, "torch got installed"
where = pathlib.Path(flexdisassembly.__file__).resolve()
assert "site-packages" in where.parts, f"imported from {where}, not from the installed wheel"
EOF
export MUJOCO_GL="${MUJOCO_GL:-egl}"
q=--quiet
step "train (jax) + evaluate"
flexdis train --algo ppo --backend jax --scenario OO --steps 4096 --seed 0 --out runs/ppo $q
test -f runs/ppo/result.json && test -f runs/ppo/policy.npz
flexdis evaluate runs/ppo --test SS --test UO --episodes 5 --json eval.json
test -s eval.json
step "tune --backend jax without torch: a population of 2 trials, exported"
flexdis tune --algo ppo --scenario OO --trials 2 --steps 2048 --eval-every 1024 --eval-episodes 2 --episodes 3 \
    --population 2 --backend jax --out tuning --export tuned.yaml
test -f tuning/trials/trial_0000/result.json && test -f tuning/trials/trial_0001/result.json && test -s tuned.yaml
python -c "import importlib.util as u; assert u.find_spec('torch') is None, 'tune installed torch'"
step "tune --backend sb3 without torch: one line naming the extra"
set +e; msg="$(flexdis tune --algo ppo --scenario OO --trials 2 --steps 2048 --backend sb3 --out tuning-sb3 2>&1)"; rc=$?; set -e
echo "$msg"
[ "$rc" = 2 ] && [ "$(printf '%s\n' "$msg" | wc -l)" = 1 ] && printf '%s' "$msg" | grep -q "flexdisassembly\[rl\]"
step "reproduce all (quick, smaller; PPO with the shipped ppo_tuned config, by name)"
flexdis reproduce all --quick --algos ppo --config ppo=ppo_tuned --seeds 1 --steps 4096 --episodes 5 --workers 2 --out quick $q
test -f quick/report.md
step "disassemble --door small"
flexdis disassemble --door small --local-planner force_feedback --json door.json $q
test -s door.json
step "ok (${SECONDS} s)"
