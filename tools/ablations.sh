#!/usr/bin/env bash
# Table 6: the ablations A-F (base, noTA, noMoCo, noIC, noDCL, full) on one ETH/UCY split, each trained with
# the same schedule as tools/reproduce.sh, predicted on <split>/test and evaluated in one report together
# with the CV and Kalman baselines.
#
#   tools/ablations.sh ../shared/data/eth_ucy /tmp/amd-results/eth-ucy --split zara1
#   tools/ablations.sh ../shared/data/eth_ucy /tmp/smoke --smoke           # tiny schedule on a slice
#   tools/ablations.sh ../shared/data/eth_ucy /tmp/abl --split univ --epochs 12 --limit-train 0 --limit-val 0 \
#       --seed S                 # docs/results.md's Table 6 at 12 epochs, once per seed
#   tools/ablations.sh ../shared/data/eth_ucy /tmp/abl --split univ --epochs 48 --limit-train 0 --limit-val 0 \
#       --set contrastive.augment.random_mirror=true --seed S     # at the shipped univ model's schedule
#
# OUT is best the folder of `tools/reproduce.sh eth-ucy`: its preprocessed data/ is reused, and so is its
# full-model run of the split (F) when it was trained with exactly the same options (runs/<split>.args).
# Runs go to OUT/ablations/<split>/<ablation>, the report to OUT/ablations/<split>/report (with --seed S other
# than 0: OUT/ablations/<split>-seedS/, so several seeds show how much of a difference is seed noise).
#
# Options: --split S (default zara1), --epochs N, --limit-train N, --limit-val N, --seed S, --smoke,
#          --variants "base noTA ..." (default: all six), --set KEY=VALUE (an `amd train` setting for every
#          variant, repeatable: e.g. the shipped model's recipe), --record DIR (also copy schedule.json and
#          report/report.json to DIR/<split>[-seedS]/, e.g. docs/ablations: what tools/make_results.py
#          --ablations reads to build Table 6, small enough to keep in git).
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

[[ $# -ge 2 ]] || usage
RAW="$1" OUT="$2"; shift 2
EPOCHS="" LIMIT_TRAIN="" LIMIT_VAL=1000 SPLIT=zara1 SEED=0 SMOKE=0 VARIANTS="base noTA noMoCo noIC noDCL full"
SETTINGS=() RECORD=""
while [[ $# -gt 0 ]]; do
    case "$1" in
        --split) SPLIT="$2"; shift 2 ;;
        --variants) VARIANTS="$2"; shift 2 ;;
        --set) SETTINGS+=(--set "$2"); shift 2 ;;
        --record) RECORD="$2"; shift 2 ;;
        *) common_opt "$@" || usage; shift "$NSHIFT" ;;
    esac
done
check_raw_make_out
set_schedule eth-ucy
TRAIN_SET+=("${SETTINGS[@]}")
DIR="$OUT/ablations/$SPLIT"
[[ "$SEED" == 0 ]] || DIR="$OUT/ablations/$SPLIT-seed$SEED"    # another seed: the spread between seeds
mkdir -p "$DIR"
printf '{"dataset": "eth-ucy", "split": "%s", "epochs": %s, "limit_train": %s, "limit_val": %s, "seed": %s, "smoke": %s, "variants": "%s", "settings": "%s", "commit": "%s"}\n' \
    "$SPLIT" "$EPOCHS" "$LIMIT_TRAIN" "$LIMIT_VAL" "$SEED" "$SMOKE" "$VARIANTS" "${SETTINGS[*]}" "$(code_commit)" > "$DIR/schedule.json"
log "ablations on $SPLIT: $EPOCHS epochs x $([[ "$LIMIT_TRAIN" == 0 ]] && echo all || echo "$LIMIT_TRAIN") samples, seed $SEED -> $DIR"

SRC="$RAW"
if [[ "$SMOKE" == 1 ]]; then
    SRC="$OUT/raw-slice"
    [[ -d "$SRC/$SPLIT" ]] || slice_eth_ucy "$RAW" "$SPLIT" 1500 "$SRC"
fi
[[ -f "$OUT/data/manifest.json" ]] || timed "preprocess" "$AMD" preprocess eth-ucy "$SRC" --out "$OUT/data"
[[ -f "$OUT/data/$SPLIT/test/tails.parquet" ]] || \
    timed "label-tail" "$AMD" label-tail "$OUT/data/$SPLIT/test" $([[ "$SMOKE" == 1 ]] && echo --no-figures)

preds=()
for variant in $VARIANTS; do
    args=("$OUT/data" --train-part "$SPLIT/train" --val-part "$SPLIT/val" "${TRAIN_SET[@]}" --ablation "$variant")
    run="$DIR/$variant"
    full="$OUT/runs/$SPLIT"
    if [[ "$variant" == full && ! -e "$run" && -f "$full/best.pt" && -f "$full.args" \
          && "$(cat "$full.args")" == "${args[*]} --epochs $EPOCHS" ]]; then
        log "full: reusing $full (same schedule)"
        ln -s "$full" "$run"
    fi
    train_run "ablation $variant$([[ "$SEED" == 0 ]] || echo " seed $SEED")" "$run" "$EPOCHS" "${args[@]}"
    predict_models "$OUT/data/$SPLIT/test" "$DIR/predictions" "$run/best.pt" "$variant"
    preds+=("$DIR/predictions/$variant.parquet")
done
timed "evaluate ablations" "$AMD" evaluate "${preds[@]}" "$DIR/predictions/cv.parquet" \
    "$DIR/predictions/kalman.parquet" --data "$OUT/data/$SPLIT/test" --out "$DIR/report" --overwrite \
    "${EVAL_SET[@]}" > "$DIR/evaluate.log"
OUT="$DIR" keep_report
if [[ -n "$RECORD" ]]; then
    rec="$RECORD/$(basename "$DIR")"
    rm -rf "$rec" && mkdir -p "$rec/report"
    cp "$DIR/schedule.json" "$rec/" && cp "$DIR/report/report.json" "$rec/report/"
    log "recorded: $rec"
fi
log "done: report at $DIR/report/report.md"
echo "report: $DIR/report/report.md"
