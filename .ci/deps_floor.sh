#!/usr/bin/env bash
# Each direct dependency at the lowest version pyproject.toml allows: install it in a fresh
# venv (the other packages at constraints.txt's versions or the newest) and run the commands
# that use it. Run by hand (not in CI: each check is a fresh install plus, for the JAX stack,
# a compile; about a minute each on 2 cores with a warm pip cache):
#
#   .ci/deps_floor.sh                       every floor below
#   .ci/deps_floor.sh gymnasium==1.0.0      one requirement (e.g. to show that 1.0.0 fails)
#
# Prints one line per requirement: ok, FAIL (the commands failed) or NO-RESOLVE (pip could
# not install that version with the rest); exits 1 if any is not ok.
set -uo pipefail
src="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-python3}"
work="$(mktemp -d "${TMPDIR:-/tmp}/flexdis-floor.XXXXXX")"
trap 'rm -rf "$work"' EXIT

# requirement | extras to install with it | smoke: core (env, baselines, figures) or jax (train + evaluate)
FLOORS=(
    "numpy==1.26.0||core"
    "gymnasium==1.1.0||core"
    "pyyaml==6.0||core"
    "rich==13.0.0||core"
    "matplotlib==3.8.0||core"
    # the JAX stack together: optax 0.2.9 (constraints.txt) needs jax >= 0.5.3, so jax's floor goes with optax's
    "jax==0.5.0 jaxlib==0.5.0 optax==0.2.4|jax|jax"
    "optax==0.2.4|jax|jax"
    "tensorboardX==2.6.2.2|jax|jax"  # 2.6 and 2.6.1 fail under numpy 2 (float() of a 1-element array)
)
# The rl extra's floors (torch>=2.3, stable-baselines3>=2.6: 2.4 and 2.5 cap gymnasium below 1.1) pull a torch
# wheel each (torch 2.3 from PyPI is the CUDA build); add them with
# FLOORS_EXTRA="torch==2.3.0|rl|sb3;stable-baselines3==2.6.0|rl|sb3".
IFS=';' read -r -a more <<< "${FLOORS_EXTRA:-}"
FLOORS+=("${more[@]}")
if [ $# -gt 0 ]; then
    FLOORS=()
    for req in "$@"; do
        case "$req" in jax*|jaxlib*|optax*|tensorboardX*) FLOORS+=("$req|jax|jax") ;;
                       torch*|stable-baselines3*) FLOORS+=("$req|rl|sb3") ;; *) FLOORS+=("$req||core") ;; esac
    done
fi

smoke() {  # $1: core, jax or sb3; runs in $work/run
    local kind="$1"
    flexdis scenarios >/dev/null &&
    flexdis baseline force_feedback --scenario UU --episodes 5 >/dev/null &&
    flexdis fields --out fields >/dev/null &&
    python - <<'EOF' || return 1
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import flexdisassembly  # registers the envs
env = gym.make(flexdisassembly.ENV_ID, scenario="UO")
check_env(env.unwrapped, skip_render_check=True)
vec = gym.make_vec(flexdisassembly.ENV_ID, num_envs=8, vectorization_mode="vector_entry_point", scenario="OO")
obs, _ = vec.reset(seed=0)
for _ in range(60):
    obs, *_ = vec.step(vec.action_space.sample())
assert obs.shape[0] == 8
EOF
    case "$kind" in
        jax) flexdis train --algo ppo --backend jax --scenario OO --steps 4096 --out r --quiet >/dev/null &&
             flexdis evaluate r --episodes 5 >/dev/null ;;
        sb3) flexdis train --algo ppo --backend sb3 --scenario OO --steps 2048 --set n_steps=64 --out r --quiet >/dev/null &&
             flexdis evaluate r --episodes 5 >/dev/null ;;
    esac
}

status=0
for entry in "${FLOORS[@]}"; do
    [ -n "$entry" ] || continue
    IFS='|' read -r reqs extras kind <<< "$entry"
    venv="$work/venv"; rm -rf "$venv" "$work/run"; mkdir -p "$work/run"
    "$python" -m venv "$venv"
    # constraints.txt without the packages under test
    names="$(for r in $reqs; do echo "${r%%[=<>!]*}"; done)"
    grep -v -i -E "^($(echo $names | tr ' ' '|'))==" "$src/constraints.txt" > "$work/constraints.txt"
    target="$src"; [ -n "$extras" ] && target="$src[$extras]"
    if ! "$venv/bin/python" -m pip install -q -c "$work/constraints.txt" "$target" $reqs > "$work/pip.log" 2>&1; then
        echo "NO-RESOLVE $reqs: $(grep -m1 -E 'ERROR|conflict' "$work/pip.log")"; status=1; continue
    fi
    got="$("$venv/bin/python" -m pip list 2>/dev/null | grep -i -E "^($(echo $names | tr ' ' '|' | sed 's/[-_]/[-_]/g')) " | tr -s ' ' | tr '\n' ' ')"
    if (cd "$work/run" && PATH="$venv/bin:$PATH" MPLBACKEND=Agg smoke "$kind"); then
        echo "ok         $reqs (installed: $got)"
    else
        echo "FAIL       $reqs (installed: $got)"; status=1
    fi
done
exit $status
