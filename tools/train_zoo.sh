#!/usr/bin/env bash
# Train the shipped models from scratch, score each on its test part and ship it into amdcli/zoo/models:
# the five ETH/UCY leave-one-out models (eth-ucy-<scene>: held out <scene>, scored on <scene>/test), the
# all-scenes pedestrian model for new data (eth-ucy-all: trained on the train files of every scene, raw/train,
# for a fixed schedule with no validation, scored on their later-in-time val files, raw/val) and the nuScenes
# model (trained on train less its 10 % scene hold-out, best.pt chosen on that hold-out, scored on val).
#
#   tools/train_zoo.sh ../shared/data/eth_ucy ../shared/data/nuscenes_pred_agentformer OUT [NAME...]
#
# NAME: only these models (eth-ucy-zara1, nuscenes, ...). Each model's `amd train` settings are its recipe,
# tools/recipes/NAME.toml (read by `amd train --config`; tests/test_zoo_recipes.py checks that each resolves to
# its shipped model's config), seed 0. A leave-one-out recipe with data.val_part = "none" trains on the train
# and val files of the other scenes together (a root of symbolic links, raw-tv/, preprocessed into
# data/eth-ucy-tv; docs/experiments.md "Training on the val files too"); otherwise it keeps <scene>/val to choose
# best.pt on. RECIPES: another recipe folder; TRAIN_SET: extra `amd train` settings for every run (KEY=VALUE
# words).
# ETH_PREDICT: `amd predict` options of the ETH/UCY models' test predictions, recorded with them (default none:
# `--speed-norm fast` was chosen after test figures were read and is dropped under docs/results.md's protocol).
# NUS_PREDICT: `amd predict` options of the nuScenes model's test predictions, recorded with it (default
# "--aggregate on --ranking miss", which gave the better hold-out figures; docs/experiments.md "Mode aggregation",
# docs/evaluate.md "Ranking for misses").
# NUS_MEMBERS: the recipes of the other runs of the nuScenes ensemble (default "nuscenes-nest5 nuscenes-nest15",
# the two nested runs the shipped ensemble joins; docs/experiments.md "Ensembles"; "" for one model).
# ZOO_SEED: train at this seed (0 included) to measure the spread between seeds, not to ship: the runs go to
# runs/NAME-seedS and are predicted and scored on their test part like the shipped run, and nothing is shipped;
# with ZOO_RECORD=DIR the report is recorded as DIR/NAME-seedS/ (report/report.json, schedule.json; no absolute
# paths), which tools/seed_spread.py reads. Without ZOO_SEED the models train at seed 0 and ship.
# Re-running continues unfinished runs (--resume) and skips finished steps. Then commit the zoo files:
#   git add amdcli/zoo/models
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

[[ $# -ge 3 ]] || usage
RAW_ETH="$1" RAW_NUS="$2" OUT="$3"; shift 3
ONLY=("$@")
RECIPES="${RECIPES:-$REPO/tools/recipes}" ETH_PREDICT="${ETH_PREDICT-}"
NUS_PREDICT="${NUS_PREDICT---aggregate on --ranking miss}" NUS_MEMBERS="${NUS_MEMBERS-nuscenes-nest5 nuscenes-nest15}"
ZOO_SEED="${ZOO_SEED-}" ZOO_RECORD="${ZOO_RECORD:-}" SUFFIX=""
[[ -z "$ZOO_SEED" ]] || SUFFIX="-seed$ZOO_SEED"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"

listed() { [[ " $1 " == *" $2 "* ]]; }                  # listed "a b c" b: is the word in the list
wanted() { [[ ${#ONLY[@]} -eq 0 ]] || listed "${ONLY[*]}" "$1"; }
sets() { local kv; for kv in $1; do printf -- '--set\n%s\n' "$kv"; done; }
# recipe_value NAME KEY: a top-level or [data] value of tools/recipes/NAME.toml, unquoted ("" where absent)
recipe_value() {
    local file="$RECIPES/$1.toml"
    [[ -f "$file" ]] || { echo "no recipe $file" >&2; exit 2; }
    awk -F' *= *' -v key="$2" '$1 == key { gsub(/"/, "", $2); print $2; exit }' "$file"
}
trainval() { [[ "$(recipe_value "$1" val_part)" == none ]]; }

# ship NAME DATA_ROOT TEST_PART [SHIP_ARGS [PREDICT_ARGS [MEMBERS]]]: train NAME's recipe, predict the test part
# with best.pt (PREDICT_ARGS but --speed-norm), evaluate, pack; then predict and evaluate the test part once
# more with the shipped (float16) file and all of PREDICT_ARGS, which the model records with the test metrics of
# those predictions (docs/shipped-models.md). MEMBERS: the recipes of more runs of an ensemble shipped as NAME
# (each trained into runs/<recipe>; the test predictions are of them all).
ship() {
    local name="$1" data="$2" test="$3" ship_args="${4:-}" predict_args="${5:-}"
    wanted "$name" || return 0
    local run="$OUT/runs/$name$SUFFIX" pred="$OUT/preds/$name$SUFFIX.parquet" report="$OUT/reports/$name$SUFFIX"
    mapfile -t extra < <(sets "${TRAIN_SET:-}")
    # a run's checkpoint records no training speed, so its own predictions leave --speed-norm out; the shipped
    # model (which records it) predicts with it, and the re-score records it
    local speed_args="" run_args="$predict_args"
    if [[ "$predict_args" =~ --speed-norm\ +[a-z]+ ]]; then
        speed_args="${BASH_REMATCH[0]}" run_args="${predict_args/"${BASH_REMATCH[0]}"/}"
    fi
    train_run "$name" "$run" "$(recipe_value "$name" epochs)" "$data" --config "$RECIPES/$name.toml" \
        --seed "${ZOO_SEED:-0}" "${extra[@]}"
    local checkpoints=(--checkpoint "$run/best.pt") member_args=() member
    for member in ${6:-}; do
        train_run "$member" "$OUT/runs/$member$SUFFIX" "$(recipe_value "$member" epochs)" "$data" \
            --config "$RECIPES/$member.toml" --seed "${ZOO_SEED:-0}" "${extra[@]}"
        checkpoints+=(--checkpoint "$OUT/runs/$member$SUFFIX/best.pt")
        member_args+=(--member "$OUT/runs/$member")
    done
    # shellcheck disable=SC2086
    [[ -f "$pred" ]] || timed "$name predict" "$AMD" predict "$data/$test" "${checkpoints[@]}" --out "$pred" $run_args
    [[ -f "$report/report.json" ]] || timed "$name evaluate" "$AMD" evaluate "$pred" --data "$data/$test" --out "$report"
    if [[ -n "$ZOO_SEED" ]]; then
        [[ -z "$ZOO_RECORD" ]] || record_seed "$name" "$report/report.json" "$test"
        return 0
    fi
    # shellcheck disable=SC2086
    timed "$name ship" "$PYTHON" "$REPO/tools/ship_model.py" "$run" "$name" "${member_args[@]}" \
        --test-report "$report/report.json" --overwrite $ship_args $run_args
    local shipped_pred="$OUT/preds/$name.shipped.parquet" shipped_report="$OUT/reports/$name.shipped"
    # shellcheck disable=SC2086
    timed "$name predict shipped" "$AMD" predict "$data/$test" --checkpoint "$name" --out "$shipped_pred" --overwrite \
        $predict_args
    timed "$name evaluate shipped" "$AMD" evaluate "$shipped_pred" --data "$data/$test" --out "$shipped_report" --overwrite
    # shellcheck disable=SC2086
    timed "$name rescore" "$PYTHON" "$REPO/tools/ship_model.py" --rescore "$name" \
        --test-report "$shipped_report/report.json" $speed_args
}

# record_seed NAME REPORT TEST: RECORD/NAME-seedS/ with the report (paths relative to OUT) and what made it
record_seed() {
    local dest="$ZOO_RECORD/$1-seed$ZOO_SEED"
    mkdir -p "$dest/report"
    "$PYTHON" - "$OUT" "$2" "$dest" "$1" "$ZOO_SEED" "$3" "$(code_commit)" <<'PY'
import json, sys
out, report, dest, name, seed, test, commit = sys.argv[1:]
open(f"{dest}/report/report.json", "w").write(open(report).read().replace(out + "/", "OUT/"))
json.dump({"recipe": name, "seed": int(seed), "test_part": test, "commit": commit},
          open(f"{dest}/schedule.json", "w"))
PY
    log "recorded $dest"
}

if [[ "$RAW_ETH" != - ]]; then
    [[ -f "$OUT/data/eth-ucy/manifest.json" ]] || timed "preprocess eth-ucy" "$AMD" preprocess eth-ucy "$RAW_ETH" --out "$OUT/data/eth-ucy"
    [[ -f "$OUT/data/eth-ucy.tails" ]] || { timed "label-tail eth-ucy" "$AMD" label-tail "$OUT/data/eth-ucy"; touch "$OUT/data/eth-ucy.tails"; }
    tv=()                             # the wanted scenes whose recipes train on the val files too
    for scene in eth hotel univ zara1 zara2; do wanted "eth-ucy-$scene" && trainval "eth-ucy-$scene" && tv+=("$scene"); done
    missing=()                        # wanted scenes the train-and-val root does not hold yet (built before without them)
    for scene in "${tv[@]}"; do [[ -d "$OUT/data/eth-ucy-tv/$scene/train" ]] || missing+=("$scene"); done
    if [[ ${#missing[@]} -gt 0 ]]; then
        for scene in "${tv[@]}"; do   # <scene>/train: the train and val files of the other scenes
            mkdir -p "$OUT/raw-tv/$scene/train"
            for f in "$RAW_ETH/$scene/train/"* "$RAW_ETH/$scene/val/"*; do ln -sfn "$(cd "$(dirname "$f")" && pwd)/$(basename "$f")" "$OUT/raw-tv/$scene/train/"; done
            for sub in val test; do ln -sfn "$(cd "$RAW_ETH/$scene/$sub" && pwd)" "$OUT/raw-tv/$scene/$sub"; done
        done
        rm -f "$OUT/data/eth-ucy-tv.tails"
        timed "preprocess eth-ucy-tv" "$AMD" preprocess eth-ucy "$OUT/raw-tv" --out "$OUT/data/eth-ucy-tv" --overwrite
    fi
    if [[ ${#tv[@]} -gt 0 && ! -f "$OUT/data/eth-ucy-tv.tails" ]]; then
        timed "label-tail eth-ucy-tv" "$AMD" label-tail "$OUT/data/eth-ucy-tv"; touch "$OUT/data/eth-ucy-tv.tails"
    fi
    for scene in eth hotel univ zara1 zara2; do
        root="$OUT/data/eth-ucy"
        wanted "eth-ucy-$scene" && trainval "eth-ucy-$scene" && root="$OUT/data/eth-ucy-tv"
        ship "eth-ucy-$scene" "$root" "$scene/test" "" "$ETH_PREDICT"
    done
    if wanted eth-ucy-all; then       # raw/ of the Social-GAN download: every scene's train and val files
        all="$OUT/raw-all/all"
        mkdir -p "$all"
        ln -sfn "$(cd "$RAW_ETH/raw/train" && pwd)" "$all/train"
        ln -sfn "$(cd "$RAW_ETH/raw/val" && pwd)" "$all/val"
        ln -sfn "$(cd "$RAW_ETH/raw/val" && pwd)" "$all/test"      # scored on, never selected on (no validation)
        [[ -f "$OUT/data/eth-ucy-all/manifest.json" ]] || timed "preprocess eth-ucy-all" "$AMD" preprocess eth-ucy "$OUT/raw-all" --out "$OUT/data/eth-ucy-all"
        [[ -f "$OUT/data/eth-ucy-all.tails" ]] || { timed "label-tail eth-ucy-all" "$AMD" label-tail "$OUT/data/eth-ucy-all"; touch "$OUT/data/eth-ucy-all.tails"; }
        ship eth-ucy-all "$OUT/data/eth-ucy-all" all/test "--scene none" "$ETH_PREDICT"
    fi
fi
if [[ "$RAW_NUS" != - ]]; then
    [[ -f "$OUT/data/nuscenes/manifest.json" ]] || timed "preprocess nuscenes" "$AMD" preprocess nuscenes "$RAW_NUS" --out "$OUT/data/nuscenes"
    # Top k% ranked by the Kalman FDE at 2 s, as tools/results_from_zoo.sh (the paper's nuScenes Table 1 horizon)
    [[ -f "$OUT/data/nuscenes.tails" ]] || { timed "label-tail nuscenes" "$AMD" label-tail "$OUT/data/nuscenes" --set prediction_error.horizon_steps=4; touch "$OUT/data/nuscenes.tails"; }
    ship nuscenes "$OUT/data/nuscenes" val "" "$NUS_PREDICT" "$NUS_MEMBERS"
fi
log "done: $OUT (runs/, preds/, reports/); \`amd models\` lists what is shipped"
