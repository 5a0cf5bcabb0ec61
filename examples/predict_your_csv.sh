#!/usr/bin/env bash
# Predict your own tracks with a shipped model: a CSV (or Parquet) of one row per (time, agent) with columns
# timestamp (s) or frame (then --fps), agent_id, x, y (m), optionally agent_type, heading, length, width.
#
#   examples/predict_your_csv.sh [TRACKS.csv] [OUT_DIR]
#
# Without a file, writes a small example CSV first. Writes OUT_DIR/<name>.predictions.parquet (+ .png, the
# config beside it) and shows what the file is with `amd info`.
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if command -v amd >/dev/null 2>&1; then AMD=amd; else AMD="$REPO/.venv/bin/amd"; fi
if [[ -x "$REPO/.venv/bin/python" ]]; then PYTHON="$REPO/.venv/bin/python"; else PYTHON=python3; fi
OUT="${2:-predict-your-csv}"
mkdir -p "$OUT"
CSV="${1:-}"
if [[ -z "$CSV" ]]; then
    CSV="$OUT/my_tracks.csv"
    "$PYTHON" - "$CSV" <<'PY'
import sys
rows = ["timestamp,agent_id,x,y,agent_type"]
for i in range(10):                                  # two walkers, 3.6 s at 2.5 Hz, passing each other
    t = 0.4 * i
    rows += [f"{t:.1f},anna,{1.3 * t:.3f},0.0,pedestrian", f"{t:.1f},ben,{6.0 - 1.1 * t:.3f},2.0,pedestrian"]
open(sys.argv[1], "w").write("\n".join(rows) + "\n")
PY
fi
name="$(basename "${CSV%.*}")"
"$AMD" predict "$CSV" --checkpoint eth-ucy-all --out "$OUT/$name.predictions.parquet" --plot --overwrite
"$AMD" info "$OUT/$name.predictions.parquet"
