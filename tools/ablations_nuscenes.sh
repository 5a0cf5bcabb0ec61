#!/usr/bin/env bash
# Table 6 on nuScenes (issue: AMD's components made to act): each variant trained from scratch on nuScenes train
# less its scene hold-out (best.pt on the hold-out), predicted on val and scored once there with `amd evaluate`
# at 2 s and 6 s, with the Top 1-5 % by the Kalman FDE at 2 s (the paper's Table 1 horizon on nuScenes).
#
#   tools/ablations_nuscenes.sh ../shared/data/nuscenes_pred_agentformer OUT --seed S [--epochs 12]
#       [--variants "base full"] [--set KEY=VALUE ...] [--record docs/ablations [--tag NAME]] [--train-only]
#
# Runs go to OUT/seedS/<variant> (one process of one thread each, so two can share 2 cores; an unfinished run is
# resumed, a finished one kept; one trained at another schedule, seed or --set than asked is refused, exit 2: runs
# with other settings need their own OUT; OUT/seedS/<variant>.settings lists a run's --set words), the report to
# OUT/seedS/report; --record copies schedule.json and report/report.json (paths relative to OUT) to
# RECORD/nuscenes-seedS/ (RECORD/nuscenes-seedS-NAME/ with --tag, so variants run apart are recorded apart;
# tools/table6_nuscenes.py merges a seed's records). Each run's best.pt is also scored on the scene hold-out of
# train (tools/holdout_tails.py, the split choices are made on), recorded as holdout.jsonl beside the report, with
# each run's hold-out curve (tools/holdout_curves.py) under curves/.
# --train-only stops after training.
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

[[ $# -ge 2 ]] || usage
RAW="$1" OUT="$2"; shift 2
SEED=0 EPOCHS=12 VARIANTS="base noTA noMoCo noIC noDCL full" RECORD="" TAG="" TRAIN_ONLY=0 SETTINGS=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --seed) SEED="$2"; shift 2 ;;
        --epochs) EPOCHS="$2"; shift 2 ;;
        --variants) VARIANTS="$2"; shift 2 ;;
        --set) SETTINGS+=(--set "$2"); shift 2 ;;
        --record) RECORD="$2"; shift 2 ;;
        --tag) TAG="-$2"; shift 2 ;;
        --train-only) TRAIN_ONLY=1; shift ;;
        *) echo "unknown option $1" >&2; exit 2 ;;
    esac
done
mkdir -p "$OUT"
ROOT="$(cd "$OUT" && pwd)"
DATA="$ROOT/data"
[[ -f "$DATA/manifest.json" ]] || timed "preprocess" "$AMD" preprocess nuscenes "$RAW" --out "$DATA"
[[ -f "$DATA/label-tail.done" ]] || { timed "label-tail" "$AMD" label-tail "$DATA" --set prediction_error.horizon_steps=4 \
    > /dev/null; touch "$DATA/label-tail.done"; }
RUNS="$ROOT/seed$SEED"
mkdir -p "$RUNS"
WORDS=(); for w in "${SETTINGS[@]}"; do [[ "$w" == --set ]] || WORDS+=("$w"); done    # the KEY=VALUE words
for v in $VARIANTS; do
    run="$RUNS/$v"
    [[ -f "$run/config.toml" ]] && check_run_settings "$run" "epochs=$EPOCHS" "seed=$SEED" "${WORDS[@]}"
    [[ -f "$run/run.json" ]] && continue
    [[ -f "$run.settings" ]] || printf '%s\n' "${WORDS[@]}" > "$run.settings"
    resume=(); [[ -f "$run/last.pt" ]] && resume=(--resume)
    timed "train $v seed $SEED" "$AMD" train "$DATA" --ablation "$v" --out "$run" --epochs "$EPOCHS" --seed "$SEED" \
        --set processes=1 --set threads=1 "${SETTINGS[@]}" "${resume[@]}" > "$run.log" 2>&1
done
[[ "$TRAIN_ONLY" == 1 ]] && exit 0
mkdir -p "$RUNS/holdout"
HOLDOUT="$RUNS/holdout$TAG.jsonl"
rm -f "$HOLDOUT"
for v in $VARIANTS; do
    [[ -f "$RUNS/holdout/$v.jsonl" ]] || timed "holdout $v" "$PYTHON" "$REPO/tools/holdout_tails.py" "$DATA/train" \
        "$RUNS/$v/best.pt" --json "$RUNS/holdout/$v.jsonl" > /dev/null
    cat "$RUNS/holdout/$v.jsonl" >> "$HOLDOUT"
done
preds=()
for v in $VARIANTS; do
    [[ -f "$RUNS/predictions/$v.parquet" ]] || timed "predict $v" "$AMD" predict "$DATA/val" \
        --checkpoint "$RUNS/$v/best.pt" --out "$RUNS/predictions/$v.parquet" > /dev/null
    preds+=("$RUNS/predictions/$v.parquet")
done
REPORT="$RUNS/report$TAG"
timed "evaluate" "$AMD" evaluate "${preds[@]}" --data "$DATA" --out "$REPORT" --overwrite \
    --set 'horizons_s=[2.0, 6.0]' --set table1_horizon_s=2.0 > "$RUNS/evaluate$TAG.log"
if [[ -n "$RECORD" ]]; then
    dest="$RECORD/nuscenes-seed$SEED$TAG"
    mkdir -p "$dest/report"
    "$PYTHON" - "$ROOT" "$REPORT/report.json" "$dest" "$SEED" "$EPOCHS" "$VARIANTS" "${SETTINGS[*]:-}" "$HOLDOUT" <<'PY'
import json, subprocess, sys
root, report, dest, seed, epochs, variants, settings, holdout = sys.argv[1:]
text = open(report).read().replace(root + "/", "OUT/")
open(f"{dest}/report/report.json", "w").write(text)
open(f"{dest}/holdout.jsonl", "w").write(open(holdout).read().replace(root + "/", "OUT/"))
commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
json.dump({"dataset": "nuscenes", "seed": int(seed), "epochs": int(epochs), "variants": variants,
           "settings": settings, "val_part": "train:holdout", "scored_on": "val", "commit": commit},
          open(f"{dest}/schedule.json", "w"))
PY
    for v in $VARIANTS; do
        "$PYTHON" "$REPO/tools/holdout_curves.py" --record "$RUNS/$v/metrics.csv" "$dest/curves/$v.csv" > /dev/null
    done
    log "recorded $dest"
fi
