#!/usr/bin/env bash
# Re-record the shipped ETH/UCY models' test metrics with `amd predict` at the settings given (default
# --speed-norm off, the protocol of docs/results.md "How these figures were chosen"): predict each model's test
# part, evaluate it, and rescore the shipped file (weights unchanged; tools/ship_model.py --rescore).
#
#   tools/rescore_eth_ucy.sh ../shared/data/eth_ucy OUT [eth hotel univ zara1 zara2 all]
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

[[ $# -ge 2 ]] || { sed -n '2,6p' "$0" >&2; exit 2; }
RAW="$1" OUT="$2"; shift 2
SCENES="${*:-eth hotel univ zara1 zara2 all}"
mkdir -p "$OUT"
ROOT="$(cd "$OUT" && pwd)"
[[ -f "$ROOT/data/manifest.json" ]] || timed "preprocess" "$AMD" preprocess eth-ucy "$RAW" --out "$ROOT/data"
[[ -f "$ROOT/data/label-tail.done" ]] || { timed "label-tail" "$AMD" label-tail "$ROOT/data"; touch "$ROOT/data/label-tail.done"; }
if [[ " $SCENES " == *" all "* && ! -f "$ROOT/data-all/manifest.json" ]]; then   # as tools/train_zoo.sh makes it
    mkdir -p "$ROOT/raw-all/all"
    ln -sfn "$(cd "$RAW/raw/train" && pwd)" "$ROOT/raw-all/all/train"
    ln -sfn "$(cd "$RAW/raw/val" && pwd)" "$ROOT/raw-all/all/val"
    ln -sfn "$(cd "$RAW/raw/val" && pwd)" "$ROOT/raw-all/all/test"
    timed "preprocess all" "$AMD" preprocess eth-ucy "$ROOT/raw-all" --out "$ROOT/data-all"
    timed "label-tail all" "$AMD" label-tail "$ROOT/data-all"
fi
for scene in $SCENES; do
    data="$ROOT/data"; [[ "$scene" == all ]] && data="$ROOT/data-all"
    timed "predict $scene" "$AMD" predict "$data/$scene/test" --checkpoint "eth-ucy-$scene" --speed-norm off \
        --out "$ROOT/$scene.parquet" --overwrite
    timed "evaluate $scene" "$AMD" evaluate "$ROOT/$scene.parquet" --data "$data" --out "$ROOT/$scene-report" \
        --overwrite > "$ROOT/$scene-evaluate.log"
    "$PYTHON" "$REPO/tools/ship_model.py" --rescore "eth-ucy-$scene" --test-report "$ROOT/$scene-report/report.json" \
        --speed-norm off
done
