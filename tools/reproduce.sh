#!/usr/bin/env bash
# Reproduce the paper's tables on real data: preprocess -> label-tail -> train (full model) -> predict (AMD + CV
# + Kalman) -> evaluate, then print where the report is. docs/results.md is built from its output by
# tools/make_results.py.
#
#   tools/reproduce.sh eth-ucy  ../shared/data/eth_ucy                  /tmp/amd-results/eth-ucy
#   tools/reproduce.sh nuscenes ../shared/data/nuscenes_pred_agentformer /tmp/amd-results/nuscenes
#   tools/reproduce.sh eth-ucy  ../shared/data/eth_ucy /tmp/smoke --smoke   # tiny schedule on a slice
#
# ETH/UCY: the five leave-one-out splits, train on <split>/train, validate (best.pt) on <split>/val, report on
# <split>/test. nuScenes: train on `train`, report on `val` (the 9,041 prediction-challenge targets); no
# validation part (val is the test set), so the model of the last epoch (last.pt) is evaluated.
#
# Options (defaults = the schedule of docs/results.md; the paper trains far longer on a GPU):
#   --epochs N        epochs per training run
#   --limit-train N   evenly spaced training samples per run (0 = all)
#   --limit-val N     validation samples per epoch (ETH/UCY)
#   --splits "A B"    ETH/UCY splits to run (default: eth hotel univ zara1 zara2)
#   --seed S          training seed (default 0)
#   --smoke           a tiny schedule on a slice of the data (CI): 1 epoch, 256 samples, a small model
# Re-running with the same OUT skips what is done; a larger --epochs continues the runs (amd train --resume).
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

[[ $# -ge 3 ]] || usage
DATASET="$1" RAW="$2" OUT="$3"; shift 3
EPOCHS="" LIMIT_TRAIN="" LIMIT_VAL=1000 SPLITS="eth hotel univ zara1 zara2" SEED=0 SMOKE=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --splits) SPLITS="$2"; shift 2 ;;
        *) common_opt "$@" || usage; shift "$NSHIFT" ;;
    esac
done
check_raw_make_out

set_schedule "$DATASET"
[[ "$SMOKE" == 1 && "$DATASET" == eth-ucy && "$SPLITS" == "eth hotel univ zara1 zara2" ]] && SPLITS="zara1"
TRAIN_SET+=(--ablation full)
printf '{"dataset": "%s", "raw": "%s", "epochs": %s, "limit_train": %s, "limit_val": %s, "seed": %s, "smoke": %s, "splits": "%s", "commit": "%s"}\n' \
    "$DATASET" "$RAW" "$EPOCHS" "$LIMIT_TRAIN" "$LIMIT_VAL" "$SEED" "$SMOKE" "$SPLITS" "$(code_commit)" > "$OUT/schedule.json"
log "reproduce $DATASET: $EPOCHS epochs x $LIMIT_TRAIN samples, seed $SEED -> $OUT"

case "$DATASET" in
eth-ucy)
    SRC="$RAW"
    if [[ "$SMOKE" == 1 ]]; then
        SRC="$OUT/raw-slice"
        for split in $SPLITS; do [[ -d "$SRC/$split" ]] || slice_eth_ucy "$RAW" "$split" 1500 "$SRC"; done
    fi
    [[ -f "$OUT/data/manifest.json" ]] || timed "preprocess" "$AMD" preprocess eth-ucy "$SRC" --out "$OUT/data"
    first="$(set -- $SPLITS; echo "$1")"
    [[ -f "$OUT/data/$first/test/tails.parquet" ]] || \
        timed "label-tail" "$AMD" label-tail "$OUT/data" $([[ "$SMOKE" == 1 ]] && echo --no-figures)
    preds=()
    for split in $SPLITS; do
        train_run "train $split" "$OUT/runs/$split" "$EPOCHS" "$OUT/data" --train-part "$split/train" \
            --val-part "$split/val" "${TRAIN_SET[@]}"
        predict_models "$OUT/data/$split/test" "$OUT/predictions/$split" "$OUT/runs/$split/best.pt"
        preds+=("$OUT/predictions/$split/amd.parquet" "$OUT/predictions/$split/cv.parquet"
                "$OUT/predictions/$split/kalman.parquet")
    done
    timed "evaluate" "$AMD" evaluate "${preds[@]}" --data "$OUT/data" --out "$OUT/report" --overwrite \
        "${EVAL_SET[@]}" > "$OUT/evaluate.log"
    keep_report
    ;;
nuscenes)
    [[ -f "$OUT/data/manifest.json" ]] || timed "preprocess" "$AMD" preprocess nuscenes "$RAW" --out "$OUT/data"
    # Top k% ranked by the Kalman FDE at 2 s: the horizon of the paper's nuScenes Table 1.
    [[ -f "$OUT/data/val/tails.parquet" ]] || \
        timed "label-tail" "$AMD" label-tail "$OUT/data" --set prediction_error.horizon_steps=4 \
            $([[ "$SMOKE" == 1 ]] && echo --no-figures)
    train_run "train nuscenes" "$OUT/runs/nuscenes" "$EPOCHS" "$OUT/data" --train-part train --val-part none \
        --set model.num_modes=10 "${TRAIN_SET[@]}"
    predict_models "$OUT/data/val" "$OUT/predictions/val" "$OUT/runs/nuscenes/last.pt"
    timed "evaluate" "$AMD" evaluate "$OUT/predictions/val/amd.parquet" "$OUT/predictions/val/cv.parquet" \
        "$OUT/predictions/val/kalman.parquet" --data "$OUT/data/val" --out "$OUT/report" --overwrite \
        "${EVAL_SET[@]}" > "$OUT/evaluate.log"
    keep_report
    if [[ "$SMOKE" != 1 ]]; then      # Table 7: inference time per scene on this CPU (synthetic nuScenes-sized)
        timed "benchmark predict" "$PYTHON" "$REPO/benchmarks/predict.py" --threads 1 > "$OUT/benchmark_predict.txt"
    fi
    ;;
*) echo "error: unknown data set '$DATASET' (eth-ucy or nuscenes)" >&2; exit 2 ;;
esac
log "done: report at $OUT/report/report.md"
echo "report: $OUT/report/report.md"
