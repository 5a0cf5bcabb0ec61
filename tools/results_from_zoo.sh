#!/usr/bin/env bash
# Regenerate the figures of docs/results.md from the models shipped in amdcli/zoo/models (minutes, no training):
# preprocess + label-tail the raw data, predict every test part with the shipped model scored on it (ETH/UCY: the
# leave-one-out model that held the scene out) plus the CV and Kalman baselines, evaluate, and write OUT/zoo.json
# (`amd models --json`: the models used). Then build the page:
#
#   tools/results_from_zoo.sh ../shared/data/eth_ucy ../shared/data/nuscenes_pred_agentformer /tmp/zoo-results
#   .venv/bin/python tools/make_results.py --zoo /tmp/zoo-results --out docs/results.md --readme README.md
#
# Give "-" for a data set to skip it; a data set with no shipped model is skipped (its cells: "not yet run").
# The data are preprocessed with amdcli's defaults and refused (exit 2) if a model was trained on another
# preprocessing. Re-running with the same OUT reuses the preprocessed data and the tails.
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

[[ $# -eq 3 ]] || usage
RAW_ETH="$1" RAW_NUS="$2" OUT="$3"
mkdir -p "$OUT"
ROOT="$(cd "$OUT" && pwd)"
"$AMD" models --json > "$ROOT/zoo.json"

# models_of DATASET: "name test-part" per shipped model of DATASET that has a recorded test part.
models_of() {
    "$PYTHON" - "$ROOT/zoo.json" "$1" <<'PY'
import json, sys
for e in json.load(open(sys.argv[1])):
    parts = e.get("metrics", {}).get("parts", [])
    if e["dataset"] == sys.argv[2] and parts and (e["dataset"] != "eth-ucy" or e.get("scene")):
        print(e["name"], parts[0])
PY
}

# fits NAME DATA_ROOT: refuse (exit 2) a model trained on data preprocessed otherwise.
fits() {
    "$PYTHON" - "$1" "$2" <<'PY' || exit 2
import sys
from amdcli.zoo import get
from amdcli.zoo.check import preprocess_mismatch
diff = preprocess_mismatch(get(sys.argv[1]).contract, sys.argv[2])
if diff:
    sys.exit(f"error: {sys.argv[2]}: not preprocessed as model {sys.argv[1]} expects ({diff})")
PY
}

# score DATASET RAW LABEL_TAIL_OPTIONS...: preprocess, label-tail, predict with each shipped model, evaluate.
score() {
    local dataset="$1" raw="$2"; shift 2
    local models; models="$(models_of "$dataset")"
    if [[ "$raw" == - || -z "$models" ]]; then log "$dataset: skipped (no raw data given or no shipped model)"; return; fi
    [[ -e "$raw" ]] || { echo "error: $raw: no such file or folder" >&2; exit 2; }
    OUT="$ROOT/$dataset"
    mkdir -p "$OUT"
    [[ -f "$OUT/data/manifest.json" ]] || timed "preprocess" "$AMD" preprocess "$dataset" "$raw" --out "$OUT/data"
    [[ -f "$OUT/label-tail.done" ]] || { timed "label-tail" "$AMD" label-tail "$OUT/data" "$@"; touch "$OUT/label-tail.done"; }
    local preds=() name part
    while read -r name part; do
        fits "$name" "$OUT/data"
        predict_models "$OUT/data/$part" "$OUT/predictions/${part%%/*}" "$name"
        preds+=("$OUT/predictions/${part%%/*}/"{amd,cv,kalman}.parquet)
    done <<< "$models"
    timed "evaluate" "$AMD" evaluate "${preds[@]}" --data "$OUT/data" --out "$OUT/report" --overwrite \
        > "$OUT/evaluate.log"
    log "$dataset: report at $OUT/report/report.md"
}

score eth-ucy "$RAW_ETH"
# Top k% ranked by the Kalman FDE at 2 s: the horizon of the paper's nuScenes Table 1 (as reproduce.sh).
score nuscenes "$RAW_NUS" --set prediction_error.horizon_steps=4
echo "next: $PYTHON tools/make_results.py --zoo $ROOT --out docs/results.md --readme README.md"
