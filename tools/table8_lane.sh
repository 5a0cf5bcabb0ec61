#!/usr/bin/env bash
# Table 8 on nuScenes at Table 6's 40-epoch schedule (2e-3, seed 0): its cells one after another, each in its own
# OUT (runs/e40-TAG, the preprocessed data linked from data/nuscenes), so that no cell reuses another's run folder.
#
#   tools/table8_lane.sh TAG:KEY=VALUE[,KEY=VALUE...] [TAG:...]
#
# e.g. tools/table8_lane.sh table8-1-0.5:loss.lambda1=1,loss.lambda2=0.5. A cell already recorded under
# docs/ablations/e40-lr/nuscenes-seed0-TAG is skipped; an unfinished one resumes (tools/ablations_nuscenes.sh).
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"
[[ $# -ge 1 ]] || { sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
[[ -f data/nuscenes/label-tail.done ]] || { echo "error: data/nuscenes: no preprocessed, tail-labelled nuScenes" >&2; exit 2; }
for cell in "$@"; do
    tag="${cell%%:*}" words="${cell#*:}"
    [[ -d "docs/ablations/e40-lr/nuscenes-seed0-$tag" ]] && { echo "skip $tag: recorded" >&2; continue; }
    sets=(); IFS=, read -ra kvs <<< "$words"; for kv in "${kvs[@]}"; do sets+=(--set "$kv"); done
    mkdir -p "runs/e40-$tag"
    [[ -e "runs/e40-$tag/data" ]] || ln -sfn "$(readlink -f data/nuscenes)" "runs/e40-$tag/data"
    tools/ablations_nuscenes.sh ../shared/data/nuscenes_pred_agentformer "runs/e40-$tag" --seed 0 --epochs 40 \
        --variants full --set optim.lr=2e-3 "${sets[@]}" --record docs/ablations/e40-lr --tag "$tag"
done
