#!/usr/bin/env bash
# Continue the long experiments on a machine that starts fresh (results/*/README.md).
#
#   bash tools/continue_sweeps.sh STREAM [STREAM ...]      # from anywhere in the checkout
#
# Each stream runs resumable `python -m sarl_marl.sweep` commands, one after the other, in
# the background, from a detached worktree at the commit its trials were started from (so
# that every trial of a stream runs the same code), in a sweep folder under $SWEEPS
# (default: a `sweeps` folder beside the checkout). Before a stream starts, the published
# trials of its sweep are copied into the folder, so that the sweep skips them; unfinished
# trials resume from their checkpoints where the machine kept them. Streams that share a
# sweep folder sweep disjoint trials (no two processes ever train one run).
# Log: $SWEEPS/<stream>.log. Publish and commit as trials finish (the READMEs say how).
#
#   grid       paper grid: stage 1 without the zero-shot trials, then stage 3 (at 4c575cb)
#   zero-shot  paper grid: stage 1's zero-shot trials, shipped donors (at 82ef7d4)
#   methods    issue 19's methods on prune-still, seed 0 (at a785c85)
set -euo pipefail
REPO=$(git -C "$(dirname "$0")" rev-parse --show-toplevel)
SWEEPS=${SWEEPS:-$(dirname "$REPO")/sweeps}
mkdir -p "$SWEEPS"
SWEEP="python -m sarl_marl.sweep --backend local --workers 1"
TASKS="prune-still append-still prune-dynamic append-dynamic"
STAGE1="--seeds 0 1 2 --steps 1000000 --betas 0.01 --penalties 0.3 --zero-shot-betas 0.005"

start() {  # stream commit sweep-folder published-runs commands
    local stream=$1 commit=$2 out=$SWEEPS/$3 published=$REPO/$4 commands=$5
    local wt=$SWEEPS/wt-$commit
    [ -d "$wt" ] || git -C "$REPO" worktree add --detach -q "$wt" "$commit"
    mkdir -p "$out/runs"
    if [ -d "$published" ]; then cp -rn "$published"/. "$out/runs/"; fi
    (cd "$wt" && OUT=$out PYTHONPATH=$wt setsid nohup bash -c "$commands" \
        > "$SWEEPS/$stream.log" 2>&1 < /dev/null &)
    echo "$stream: code $wt, sweep $out, log $SWEEPS/$stream.log"
}

for stream in "$@"; do
    case $stream in
        grid) start grid 4c575cb paper-cpu results/paper-cpu/runs \
            "$SWEEP --out \$OUT --tasks $TASKS --methods ppo baseline sarl-js sarl-wd $STAGE1 &&
             $SWEEP --out \$OUT --tasks prune-dynamic --methods sarl-js baseline \
                 --betas 0.001 0.003 0.01 0.03 0.1 --penalties 0.03 0.1 0.3 1.0 \
                 --seeds 0 1 --steps 1000000" ;;
        zero-shot) start zero-shot 82ef7d4 paper-cpu results/paper-cpu/runs \
            "$SWEEP --out \$OUT --tasks $TASKS --methods zero-shot-js zero-shot-wd $STAGE1" ;;
        methods) start methods a785c85 methods results/methods/runs \
            "$SWEEP --out \$OUT --tasks prune-still \
                 --methods ppo-lag aup ppo-lag-pid aup-proj baseline-inaction \
                 --cost-limits 10 30 60 --penalties 0.3 --aup-penalties 0.1 --seeds 0 \
                 --steps 1000000" ;;
        *) echo "unknown stream: $stream (grid, zero-shot, methods)" >&2; exit 2 ;;
    esac
done
