# Shared helpers of tools/reproduce.sh and tools/ablations.sh (sourced, not run).
#
# Every stage is an `amd` command; each one is logged with its wall time to $OUT/timings.tsv
# (step, seconds, command), which tools/make_results.py turns into the schedule section of docs/results.md.
# A stage whose output already exists is skipped (AMD's predictions excepted: they follow the checkpoint), so an
# interrupted script can simply be started again;
# a training run that has a last.pt but did not finish its schedule is continued with `amd train --resume`.

set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [[ -z "${AMD:-}" ]]; then
    if command -v amd >/dev/null 2>&1; then AMD=amd; else AMD="$REPO/.venv/bin/amd"; fi
fi
if [[ -z "${PYTHON:-}" ]]; then
    if [[ -x "$REPO/.venv/bin/python" ]]; then PYTHON="$REPO/.venv/bin/python"; else PYTHON=python3; fi
fi

# One intra-op thread per command: on a loaded 2-core machine torch's default (2 threads) ran training 8x and
# prediction 3x slower (measured: docs/benchmarks.md, sections train and predict).
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"

# The code version the results come from: the checkout's commit, or COMMIT of an exported snapshot (git archive).
code_commit() {
    git -C "$REPO" rev-parse HEAD 2>/dev/null || cat "$REPO/COMMIT" 2>/dev/null || echo unknown
}

log() { printf '[%s] %s\n' "$(date -u +%H:%M:%S)" "$*" >&2; }

# usage: print the calling script's header comment (line 2 up to its first line that is no comment), exit 2.
usage() { awk 'NR > 1 { if (!/^#/) exit; sub(/^# ?/, ""); print }' "$0" >&2; exit 2; }

# timed STEP_NAME CMD...: run CMD, append "STEP_NAME<TAB>seconds<TAB>CMD" to $OUT/timings.tsv.
timed() {
    local name="$1"; shift
    log "$name: $*"
    local t0 t1
    t0=$(date +%s.%N)
    "$@"
    t1=$(date +%s.%N)
    awk -v n="$name" -v a="$t0" -v b="$t1" -v c="$*" 'BEGIN { printf "%s\t%.1f\t%s\n", n, b - a, c }' >> "$OUT/timings.tsv"
}

# common_opt "$@": one option both scripts take (--epochs, --limit-train, --limit-val, --seed, --smoke) into
# EPOCHS / LIMIT_TRAIN / LIMIT_VAL / SEED / SMOKE; sets NSHIFT to the arguments it used. Fails on anything else.
common_opt() {
    NSHIFT=2
    case "$1" in
        --epochs) EPOCHS="$2" ;;
        --limit-train) LIMIT_TRAIN="$2" ;;
        --limit-val) LIMIT_VAL="$2" ;;
        --seed) SEED="$2" ;;
        --smoke) SMOKE=1; NSHIFT=1 ;;
        *) echo "unknown option: $1" >&2; return 1 ;;
    esac
}

# check_raw_make_out: refuse a missing $RAW (exit 2), create $OUT and make it absolute.
check_raw_make_out() {
    [[ -e "$RAW" ]] || { echo "error: $RAW: no such file or folder" >&2; exit 2; }
    mkdir -p "$OUT"
    OUT="$(cd "$OUT" && pwd)"
}

# epochs_done RUN_DIR: number of epochs in its metrics.csv (0 without one).
epochs_done() {
    if [[ -f "$1/metrics.csv" ]]; then echo $(( $(wc -l < "$1/metrics.csv") - 1 )); else echo 0; fi
}

# train_run NAME RUN_DIR EPOCHS ARGS...: `amd train` into RUN_DIR unless it already holds EPOCHS epochs;
# continues a run with a last.pt (--resume), so a later session can extend the schedule with a larger EPOCHS.
# A run whose RUN_DIR.args names other ARGS (a run trained for something else) is refused, exit 2.
train_run() {
    local name="$1" run="$2" epochs="$3"; shift 3
    local done_
    if [[ -f "$run.args" && "$(sed 's/ --epochs [0-9]*$//' "$run.args")" != "$*" ]]; then
        echo "error: $run: trained with other arguments ($(cat "$run.args")); give another OUT" >&2
        exit 2
    fi
    done_=$(epochs_done "$run")
    if [[ -f "$run/best.pt" && "$done_" -ge "$epochs" ]]; then
        log "$name: $run already holds $done_ epochs, skipped"
        return
    fi
    if [[ -f "$run/last.pt" ]]; then
        timed "$name" "$AMD" train "$@" --out "$run" --epochs "$epochs" --resume --quiet
    else
        timed "$name" "$AMD" train "$@" --out "$run" --epochs "$epochs" --quiet
    fi
    echo "$* --epochs $epochs" > "$run.args"
}

# predict_models PART_DIR PRED_DIR CHECKPOINT [NAME]: AMD (file NAME.parquet, default amd; predicted anew each
# time, since the checkpoint may have changed) plus the CV and Kalman baselines on the same part (once per PRED_DIR).
predict_models() {
    local part="$1" dir="$2" ckpt="$3" name="${4:-amd}"
    mkdir -p "$dir"
    timed "predict $name $(basename "$dir")" "$AMD" predict "$part" --checkpoint "$ckpt" --out "$dir/$name.parquet" \
        --overwrite
    for model in cv kalman; do
        [[ -f "$dir/$model.parquet" ]] || \
            timed "predict $model $(basename "$dir")" "$AMD" predict "$part" --model "$model" --out "$dir/$model.parquet"
    done
}

# slice_eth_ucy RAW SPLIT LINES DEST: the first LINES rows of every file of RAW/SPLIT (a slice of the real
# data, in time order) for the smoke schedule.
slice_eth_ucy() {
    local raw="$1" split="$2" lines="$3" dest="$4"
    local sub f
    for sub in train val test; do
        mkdir -p "$dest/$split/$sub"
        for f in "$raw/$split/$sub"/*.txt; do
            head -n "$lines" "$f" > "$dest/$split/$sub/$(basename "$f")"
        done
    done
}

# set_schedule DATASET: EPOCHS, LIMIT_TRAIN, TRAIN_SET (amd train options) and EVAL_SET (amd evaluate options)
# of the real schedule or, with SMOKE=1, of the smoke one. Reads EPOCHS, LIMIT_TRAIN, LIMIT_VAL, SEED, SMOKE.
set_schedule() {
    TRAIN_SET=(--set threads=1 --set "data.limit_val=$LIMIT_VAL")
    EVAL_SET=()
    if [[ "$SMOKE" == 1 ]]; then
        EPOCHS="${EPOCHS:-1}" LIMIT_TRAIN="${LIMIT_TRAIN:-256}"
        TRAIN_SET=(--set threads=1 --set data.limit_val=64 --set model.hidden_dim=16 --set model.embedding_dim=16
                   --set contrastive.queue_size=128 --set contrastive.top_k=32 --set contrastive.n_clusters=4
                   --set optim.warmup_steps=1 --batch-size 32)
        EVAL_SET=(--set figures=false)
    elif [[ "$1" == eth-ucy ]]; then
        EPOCHS="${EPOCHS:-5}" LIMIT_TRAIN="${LIMIT_TRAIN:-6000}"
    else
        EPOCHS="${EPOCHS:-4}" LIMIT_TRAIN="${LIMIT_TRAIN:-6000}"
    fi
    TRAIN_SET+=(--set "data.limit_train=$LIMIT_TRAIN" --seed "$SEED")
}

# keep_report: a copy of OUT/report as OUT/report-epochs<EPOCHS>, so that a longer schedule later (--epochs, which
# resumes the runs and rewrites OUT/report) keeps the test figures of this one: the test-error learning curve.
keep_report() {
    rm -rf "$OUT/report-epochs$EPOCHS"
    cp -r "$OUT/report" "$OUT/report-epochs$EPOCHS"
}

# check_run_settings RUN KEY=VALUE...: exit 2 unless RUN's config.toml holds each value (a run folder trained with
# other settings is never taken for this one's), and unless RUN.settings, where written, lists these settings alone.
check_run_settings() {
    local run="$1"; shift
    "$PYTHON" - "$run" "$@" <<'PY'
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:     # Python < 3.11
    import tomli as tomllib

run, *pairs = sys.argv[1:]
cfg = tomllib.loads(Path(run, "config.toml").read_text())
bad = []
for kv in pairs:
    key, value = kv.split("=", 1)
    try:
        want = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        want = value
    have = cfg
    for part in key.split("."):
        have = have.get(part, "unset") if isinstance(have, dict) else "unset"
    if have != want:
        bad.append(f"{key} is {have!r}, not {want!r}")
sidecar = Path(run + ".settings")
extra = set(sidecar.read_text().split()) - set(pairs) if sidecar.is_file() else set()
if extra:
    bad.append(f"it was also trained with {' '.join(sorted(extra))}")
if bad:
    print(f"error: {run}: trained with other settings ({'; '.join(bad)}); give another OUT", file=sys.stderr)
    sys.exit(2)
PY
}
