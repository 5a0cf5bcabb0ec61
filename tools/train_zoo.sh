#!/usr/bin/env bash
# Train the shipped models from scratch, score each on its test part and ship it into amdcli/zoo/models:
# the five ETH/UCY leave-one-out models (eth-ucy-<scene>: trained on <scene>/train, best.pt chosen on
# <scene>/val, scored on <scene>/test), the all-scenes pedestrian model for new data (eth-ucy-all: trained on
# the train files of every scene, raw/train, for a fixed schedule with no validation, scored on their
# later-in-time val files, raw/val) and the nuScenes model (trained on train less its 10 % scene hold-out,
# best.pt chosen on that hold-out, scored on val). Default preprocessing, default `amd train` (one worker
# process per core), seed 0.
#
#   tools/train_zoo.sh ../shared/data/eth_ucy ../shared/data/nuscenes_pred_agentformer OUT [NAME...]
#
# NAME: only these models (eth-ucy-zara1, nuscenes, ...). Schedules, each defaulting to what the shipped model
# trained: ETH_EPOCHS (24, the leave-one-out models; docs/experiments.md "Schedules: ETH/UCY") but the SCENE=EPOCHS words
# of ETH_LONG ("univ=48 eth=36 hotel=36 zara2=36") for those held-out scenes, ALL_EPOCHS (24, the all-scenes model) and
# NUS_EPOCHS (60, nuScenes); extra `amd train` settings in ETH_SET / NUS_SET (e.g. ETH_SET="data.max_neighbors=8";
# NUS_SET defaults to "processes=1 threads=2", one process of batch 64, as the shipped nuScenes model trained).
# ETH_MIRROR: the held-out scenes whose models train on mirrored scenes (default "eth hotel univ", the splits
# where that gave the better val minADE_20 at 12 epochs; zara2's later re-check, triggered by a test figure, is
# dropped under docs/results.md's protocol; docs/experiments.md "Random mirror").
# ETH_WIDE: the held-out scenes whose models are 128 wide (model.hidden_dim=128; default "eth hotel zara1 zara2",
# where that gave the better val minADE_20; docs/experiments.md "Schedules: ETH/UCY"), and "all" for the
# all-scenes model, which has no validation part and so takes the settings most leave-one-out splits chose
# (ETH_MIRROR may name "all" too; by default it does not).
# ETH_REFINE: the held-out scenes whose models refine their paths (model.refine, propose-then-refine, the ETH/UCY
# default of `amd train` since it gave the better figures on univ/val and on two scenes held out of the eth split,
# 64 and 128 wide; docs/experiments.md "Propose-then-refine"); the others train with model.refine=false, as their shipped
# models did (default all five leave-one-out scenes, retrained since; "all" may be named too).
# ETH_LR1: the held-out scenes whose models train at a peak lr of 1e-3 (optim.lr=0.001), as their shipped models
# did, instead of the ETH/UCY default 2e-3 of `amd train` (chosen on two scenes held out of the eth split;
# docs/experiments.md "Schedules: ETH/UCY"); default "all": the all-scenes model, not retrained since (univ's own lr and
# width checks, triggered by a test figure, are dropped under docs/results.md's protocol).
# ETH_TRAINVAL: the held-out scenes whose models train on the train and val files of the other scenes together
# (a root of symbolic links, raw-tv/, preprocessed into data/eth-ucy-tv) for their fixed schedule with no
# validation part (default all five; docs/experiments.md "Training on the val files too"); the others keep
# <scene>/val to choose best.pt on.
# ETH_PREDICT: `amd predict` options of the ETH/UCY models' test predictions, recorded with them (default none:
# `--speed-norm fast` was chosen after test figures were read and is dropped under docs/results.md's protocol).
# NUS_PREDICT: `amd predict` options of the nuScenes model's test predictions, recorded with it (default
# "--aggregate on --ranking miss", which gave the better hold-out figures; docs/experiments.md "Mode aggregation",
# docs/evaluate.md "Ranking for misses").
# NUS_MEMBERS: the other runs of the nuScenes ensemble, words TAG:SEED[:KEY=VALUE+...] (default "nest5:0:loss.nested_modes=[5]
# nest15:0:loss.nested_modes=[1,5]", the two nested runs the shipped ensemble joins; docs/experiments.md "Ensembles"; "" for one model).
# Re-running continues unfinished runs (--resume) and skips finished steps. Then commit the zoo files:
#   git add amdcli/zoo/models
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

[[ $# -ge 3 ]] || usage
RAW_ETH="$1" RAW_NUS="$2" OUT="$3"; shift 3
ONLY=("$@")
ETH_EPOCHS="${ETH_EPOCHS:-24}" ALL_EPOCHS="${ALL_EPOCHS:-24}" ETH_LONG="${ETH_LONG-univ=48 eth=36 hotel=36 zara2=36}"
ETH_MIRROR="${ETH_MIRROR-eth hotel univ}" ETH_WIDE="${ETH_WIDE-eth hotel zara1 zara2 all}"
ETH_REFINE="${ETH_REFINE-eth hotel univ zara1 zara2}" ETH_LR1="${ETH_LR1-all}" ETH_TRAINVAL="${ETH_TRAINVAL-eth hotel univ zara1 zara2}" ETH_PREDICT="${ETH_PREDICT-}"
NUS_EPOCHS="${NUS_EPOCHS:-60}" NUS_SET="${NUS_SET-processes=1 threads=2}" NUS_PREDICT="${NUS_PREDICT---aggregate on --ranking miss}"
NUS_MEMBERS="${NUS_MEMBERS-nest5:0:loss.nested_modes=[5] nest15:0:loss.nested_modes=[1,5]}"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"

listed() { [[ " $1 " == *" $2 "* ]]; }                  # listed "a b c" b: is the word in the list
wanted() { [[ ${#ONLY[@]} -eq 0 ]] || listed "${ONLY[*]}" "$1"; }
sets() { local kv; for kv in $1; do printf -- '--set\n%s\n' "$kv"; done; }
# eth_settings SCENE: the `amd train` settings of the model holding SCENE out ("all": the all-scenes model)
eth_settings() {
    local settings="${ETH_SET:-}"
    listed "$ETH_MIRROR" "$1" && settings+=" contrastive.augment.random_mirror=true"
    listed "$ETH_WIDE" "$1" && settings+=" model.hidden_dim=128"
    listed "$ETH_REFINE" "$1" && settings+=" model.refine=true" || settings+=" model.refine=false"
    listed "$ETH_LR1" "$1" && settings+=" optim.lr=0.001"
    printf '%s' "$settings"
}

# ship NAME DATA_ROOT TRAIN_ARGS TEST_PART SETS EPOCHS [SHIP_ARGS [PREDICT_ARGS [MEMBERS]]]: train (seed 0), predict
# the test part with best.pt (PREDICT_ARGS but --speed-norm), evaluate, pack; then predict and evaluate the test
# part once more with the shipped (float16) file and all of PREDICT_ARGS, which the model records with the test
# metrics of those predictions
# (docs/shipped-models.md). MEMBERS: more runs of an ensemble shipped as NAME, words TAG:SEED[:KEY=VALUE+...]
# (each trained as NAME plus those settings into runs/NAME-TAG; the test predictions are of them all).
ship() {
    local name="$1" data="$2" train_args="$3" test="$4" settings="$5" epochs="$6" ship_args="${7:-}" predict_args="${8:-}"
    wanted "$name" || return 0
    local run="$OUT/runs/$name" pred="$OUT/preds/$name.parquet" report="$OUT/reports/$name"
    mapfile -t extra < <(sets "$settings")
    # a run's checkpoint records no training speed, so its own predictions leave --speed-norm out; the shipped
    # model (which records it) predicts with it, and the re-score records it
    local speed_args="" run_args="$predict_args"
    if [[ "$predict_args" =~ --speed-norm\ +[a-z]+ ]]; then
        speed_args="${BASH_REMATCH[0]}" run_args="${predict_args/"${BASH_REMATCH[0]}"/}"
    fi
    # shellcheck disable=SC2086
    train_run "$name" "$run" "$epochs" "$data" $train_args --seed 0 "${extra[@]}"
    local checkpoints=(--checkpoint "$run/best.pt") member_args=() word tag seed more
    for word in ${9:-}; do
        IFS=: read -r tag seed more <<< "$word"
        mapfile -t member_extra < <(sets "$settings ${more//+/ }")
        # shellcheck disable=SC2086
        train_run "$name-$tag" "$run-$tag" "$epochs" "$data" $train_args --seed "$seed" "${member_extra[@]}"
        checkpoints+=(--checkpoint "$run-$tag/best.pt")
        member_args+=(--member "$run-$tag")
    done
    # shellcheck disable=SC2086
    [[ -f "$pred" ]] || timed "$name predict" "$AMD" predict "$data/$test" "${checkpoints[@]}" --out "$pred" $run_args
    [[ -f "$report/report.json" ]] || timed "$name evaluate" "$AMD" evaluate "$pred" --data "$data/$test" --out "$report"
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

if [[ "$RAW_ETH" != - ]]; then
    [[ -f "$OUT/data/eth-ucy/manifest.json" ]] || timed "preprocess eth-ucy" "$AMD" preprocess eth-ucy "$RAW_ETH" --out "$OUT/data/eth-ucy"
    [[ -f "$OUT/data/eth-ucy.tails" ]] || { timed "label-tail eth-ucy" "$AMD" label-tail "$OUT/data/eth-ucy"; touch "$OUT/data/eth-ucy.tails"; }
    tv=()                             # the ETH_TRAINVAL scenes that are wanted
    for scene in $ETH_TRAINVAL; do wanted "eth-ucy-$scene" && tv+=("$scene"); done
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
        epochs="$ETH_EPOCHS"
        for kv in $ETH_LONG; do [[ "${kv%%=*}" == "$scene" ]] && epochs="${kv#*=}"; done
        if listed "$ETH_TRAINVAL" "$scene"; then
            ship "eth-ucy-$scene" "$OUT/data/eth-ucy-tv" "--train-part $scene/train --val-part none" "$scene/test" \
                "$(eth_settings "$scene")" "$epochs" "" "$ETH_PREDICT"
        else
            ship "eth-ucy-$scene" "$OUT/data/eth-ucy" "--train-part $scene/train" "$scene/test" "$(eth_settings "$scene")" \
                "$epochs" "" "$ETH_PREDICT"
        fi
    done
    if wanted eth-ucy-all; then       # raw/ of the Social-GAN download: every scene's train and val files
        all="$OUT/raw-all/all"
        mkdir -p "$all"
        ln -sfn "$(cd "$RAW_ETH/raw/train" && pwd)" "$all/train"
        ln -sfn "$(cd "$RAW_ETH/raw/val" && pwd)" "$all/val"
        ln -sfn "$(cd "$RAW_ETH/raw/val" && pwd)" "$all/test"      # scored on, never selected on (no validation)
        [[ -f "$OUT/data/eth-ucy-all/manifest.json" ]] || timed "preprocess eth-ucy-all" "$AMD" preprocess eth-ucy "$OUT/raw-all" --out "$OUT/data/eth-ucy-all"
        [[ -f "$OUT/data/eth-ucy-all.tails" ]] || { timed "label-tail eth-ucy-all" "$AMD" label-tail "$OUT/data/eth-ucy-all"; touch "$OUT/data/eth-ucy-all.tails"; }
        ship eth-ucy-all "$OUT/data/eth-ucy-all" "--train-part all/train --val-part none" all/test \
            "$(eth_settings all)" "$ALL_EPOCHS" "--scene none" "$ETH_PREDICT"
    fi
fi
if [[ "$RAW_NUS" != - ]]; then
    [[ -f "$OUT/data/nuscenes/manifest.json" ]] || timed "preprocess nuscenes" "$AMD" preprocess nuscenes "$RAW_NUS" --out "$OUT/data/nuscenes"
    # Top k% ranked by the Kalman FDE at 2 s, as tools/results_from_zoo.sh (the paper's nuScenes Table 1 horizon)
    [[ -f "$OUT/data/nuscenes.tails" ]] || { timed "label-tail nuscenes" "$AMD" label-tail "$OUT/data/nuscenes" --set prediction_error.horizon_steps=4; touch "$OUT/data/nuscenes.tails"; }
    ship nuscenes "$OUT/data/nuscenes" "--train-part train" val "$NUS_SET" "$NUS_EPOCHS" "" "$NUS_PREDICT" "$NUS_MEMBERS"
fi
log "done: $OUT (runs/, preds/, reports/); \`amd models\` lists what is shipped"
