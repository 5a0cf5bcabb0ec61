"""Ship a finished training run with amdcli: write amdcli/zoo/models/NAME.amdw (weights only) and its index entry.

The run folder gives the weights (the checkpoint the test predictions were made with: best.pt, else last.pt),
its config and schedule; the `amd evaluate` report of its test predictions gives the test metrics and the test
part (for the data contract and the slice check). Afterwards commit the two files:

    .venv/bin/python tools/ship_model.py runs/zara1 eth-ucy-zara1 --test-report reports/zara1/report.json
    git add amdcli/zoo/models/eth-ucy-zara1.amdw amdcli/zoo/models/index.json

An ensemble of runs ships as one model: predict its test part with one --checkpoint per run, then

    .venv/bin/python tools/ship_model.py runs/a nuscenes --member runs/b --member runs/c --test-report R

(a shipped single model stands in for a run by its name, with its shipped weights and provenance:
`ship_model.py nuscenes nuscenes --member runs/b --test-report R --overwrite`).

After a change to how predictions are ranked or scored, re-record a shipped model's test metrics and slice
check from a new report of its predictions (weights and provenance unchanged):

    .venv/bin/python tools/ship_model.py --rescore eth-ucy-zara1 --test-report reports/zara1/report.json

A file shipped before amdcli sealed its records (meta_sha256) is sealed, with nothing else changed:

    .venv/bin/python tools/ship_model.py --reseal nuscenes

A shipped model packed before amdcli recorded the training speed gets it (for `amd predict --speed-norm`) from its
train part, with nothing else changed:

    .venv/bin/python tools/ship_model.py --speed-reference eth-ucy-zara1 data/eth-ucy

A model whose test predictions were made with `amd predict --aggregate on` (chosen on its run's validation
part) records that with --aggregate on, so that `amd predict`'s auto does the same for its users; so does
--ranking miss for predictions made with `amd predict --ranking miss`.

Names in use: eth-ucy-<scene> (the leave-one-out model that held <scene> out), eth-ucy-all (every scene),
nuscenes. The held-out scene is read from the run's train part ("zara1/train" -> zara1); --scene overrides it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from amdcli.errors import AmdInputError
sys.path.insert(0, str(Path(__file__).resolve().parent))
from zoo_pack import record_speed_reference, rescore_shipped, reseal_shipped, ship_run  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("run_dir", type=Path, nargs="?", help="the `amd train --out` folder (best.pt / last.pt, "
                                                          "config.toml), or with --member a shipped model's name; "
                                                          "not with --rescore")
    ap.add_argument("name", nargs="?", help="the zoo name, e.g. eth-ucy-zara1, eth-ucy-all, nuscenes")
    ap.add_argument("--rescore", metavar="NAME", default=None,
                    help="re-record the shipped model NAME's metrics and slice check from --test-report")
    ap.add_argument("--test-report", type=Path, default=None,
                    help="report.json of `amd evaluate` on this run's test predictions (required but with "
                         "--speed-reference)")
    ap.add_argument("--speed-reference", nargs=2, metavar=("NAME", "DATA_ROOT"), default=None,
                    help="record the shipped model NAME's training speed (for `amd predict --speed-norm`), from "
                         "its train part under the preprocessed DATA_ROOT; nothing else changes")
    ap.add_argument("--reseal", metavar="NAME", default=None,
                    help="rewrite the shipped model NAME as it is with its records sealed (meta_sha256), for files "
                         "shipped before amdcli sealed them; nothing else changes")
    ap.add_argument("--test-data", type=Path, default=None,
                    help="the test part folder (default: the source recorded in the predictions)")
    ap.add_argument("--scene", default=None, help="held-out ETH/UCY scene; 'none' for an all-scenes or "
                                                  "nuScenes model (default: from the train part)")
    ap.add_argument("--report-model", default=None, help="the model's name in the report when it holds several")
    ap.add_argument("--commit", action="append", default=None,
                    help="code commit the run was trained at (default: this checkout's HEAD, '-dirty' with local "
                         "changes); for an ensemble once for all runs or once per run, in order")
    ap.add_argument("--zoo", type=Path, default=None, help="zoo folder (default: amdcli/zoo/models, or $AMD_ZOO_DIR)")
    ap.add_argument("--aggregate", choices=("on", "off"), default=None,
                    help="record `amd predict --aggregate` for the model's auto (default: off; with --rescore: "
                         "keep what it records)")
    ap.add_argument("--ranking", choices=("coverage", "miss"), default=None,
                    help="record `amd predict --ranking` for the model's auto (default: coverage; with --rescore: "
                         "keep what it records)")
    ap.add_argument("--speed-norm", choices=("on", "fast", "off"), default=None,
                    help="record `amd predict --speed-norm` for the model's auto (default: off; with --rescore: "
                         "keep what it records)")
    ap.add_argument("--member", type=Path, action="append", default=[], metavar="RUN_DIR",
                    help="another run (or shipped model) of an ensemble shipped as one model (repeat; the report's "
                         "predictions must come from `amd predict --checkpoint RUN_DIR/best.pt --checkpoint "
                         "MEMBER/best.pt ...`)")
    ap.add_argument("--overwrite", action="store_true", help="replace a shipped model of the same name")
    args = ap.parse_args(argv)
    if args.speed_reference:
        try:
            entry = record_speed_reference(args.speed_reference[0], Path(args.speed_reference[1]), zoo=args.zoo)
        except AmdInputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"recorded the training speed of {entry['name']}, sha256 {entry['sha256'][:12]}…")
        return 0
    if args.reseal:
        try:
            entry = reseal_shipped(args.reseal, zoo=args.zoo)
        except AmdInputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"resealed {entry['name']}, sha256 {entry['sha256'][:12]}…")
        return 0
    if args.test_report is None:
        ap.error("--test-report is required")
    if args.rescore and (args.run_dir is not None or args.member):
        ap.error("--rescore takes no RUN_DIR / NAME / --member")
    if not args.rescore and (args.run_dir is None or args.name is None):
        ap.error("give RUN_DIR and NAME (or --rescore NAME)")
    predict = {key: value for key, value in (("aggregate", args.aggregate), ("ranking", args.ranking),
                                             ("speed_norm", args.speed_norm)) if value}
    try:
        if args.rescore:
            entry = rescore_shipped(args.rescore, args.test_report, zoo=args.zoo, test_data=args.test_data,
                                    report_model=args.report_model, predict=predict)
        else:
            entry = ship_run(args.run_dir, args.name, args.test_report, zoo=args.zoo, test_data=args.test_data,
                             scene=args.scene, report_model=args.report_model,
                             commit=args.commit[0] if args.commit and len(args.commit) == 1 else args.commit,
                             overwrite=args.overwrite, predict=predict, members=args.member)
    except AmdInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.rescore:
        print(f"re-recorded {entry['name']}: metrics of {', '.join(entry['metrics']['parts'])}, sha256 "
              f"{entry['sha256'][:12]}…")
    else:
        print(f"shipped {entry['name']}: {entry['file']} ({entry['bytes'] / 1e6:.2f} MB, sha256 "
              f"{entry['sha256'][:12]}…), {entry['dataset']} {entry['scene'] or ''}, trained on "
              f"{entry['provenance']['train_part']}, validated on {entry['provenance']['val_part']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
