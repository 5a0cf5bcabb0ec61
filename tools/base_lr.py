"""The base (Table 6's A) at its own peak lr against the full model (docs/experiments.md, "The base at its own
peak lr"): the lr is chosen on the scene hold-out of train (lowest All minADE_10 at 6 s of seed 0's best.pt, the
criterion best.pt is kept by), then that lr's val seeds are held to the Table 6 rule against full's recorded
12-epoch seeds: full beats it on val's Top 1 % at 2 s, on minADE and minFDE, by more than two standard errors of
the difference (Welch) and by at least 5 %, and is not worse on All (at 2 s and 6 s) by more than two standard
errors. The full model is Table 6's (its 4e-3 seeds) unless --full names the setting of a full run recorded beside
the base's (when that lr won full's own hold-out check). --epochs reads another schedule's records, where Table 6's
own base (4e-3) with a hold-out record is a candidate too.

    .venv/bin/python tools/base_lr.py docs/ablations/base-lr docs/ablations [--full optim.lr=2e-3]
    .venv/bin/python tools/base_lr.py docs/ablations/e40-lr docs/ablations/e40 --epochs 40 [--full optim.lr=2e-3] [--seed S]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from holdout_choice import holdout_records, table as holdout_table  # noqa: E402
from results_inputs import seed_effect  # noqa: E402
from table6_nuscenes import TABLE6_EPOCHS, cell_effects, seed_records  # noqa: E402
from table8_nuscenes import CELLS, LABELS, at_schedule, setting_records  # noqa: E402

TABLE6_RUN = "Table 6 (lr 4e-3)"    # the recorded runs without extra settings


def lr_only(records: dict[str, object]) -> dict[str, object]:
    """The entries whose settings set the lr alone: a Table 8 cell recorded beside the lr runs (its own loss
    weights or momenta) is no candidate lr."""
    return {name: v for name, v in records.items() if all(w.startswith("optim.lr=") for w in name.split())}


def chosen_lr(holdout: dict[str, dict[int, dict]]) -> str:
    """The setting whose seed-0 run has the lowest hold-out All minADE_10 at 6 s."""
    at_seed0 = {name: seeds[0][(6.0, "all")][0] for name, seeds in holdout.items() if 0 in seeds}
    return min(at_seed0, key=at_seed0.get)


def val_records(root: Path, variant: str = "base", seed: int | None = None) -> dict[str, list[dict]]:
    """{settings: [`variant`'s val cells, one per seed]} of the records under `root` (of `seed` alone if given)."""
    out: dict[str, list[dict]] = {}
    for settings, s, cells in setting_records(root, "nuscenes-seed*", variant):
        if seed is None or s == seed:
            out.setdefault(settings, []).append(cells)
    return out


def full_holdout(lr_root: Path, table6_root: Path, epochs: int) -> dict[str, dict[int, dict]]:
    """The full model's seed-0 hold-out records by setting: those beside the base's, and its own schedule's
    (TABLE6_RUN) where that record has a hold-out (the 12-epoch Table 6 runs have none)."""
    out = _seed0(lr_only(at_schedule(holdout_records(lr_root, "full"), epochs)))
    own = _seed0(at_schedule(holdout_records(table6_root, "full"), epochs)).get("")
    if out and own:
        out[TABLE6_RUN] = own
    return out


def chosen_full(lr_root: Path, table6_root: Path, epochs: int) -> str:
    """The full model's setting by its own hold-out ('' = its Table 6 runs), where both candidates have one."""
    holdout = full_holdout(lr_root, table6_root, epochs)
    if TABLE6_RUN not in holdout:
        raise SystemExit(f"no hold-out record of the full model's own {epochs}-epoch runs under {table6_root}")
    best = chosen_lr(holdout)
    return "" if best == TABLE6_RUN else best


def _seed0(holdout: dict[str, dict[int, dict]]) -> dict[str, dict[int, dict]]:
    """Each setting's seed-0 run alone (what the choice reads)."""
    return {name: {0: seeds[0]} for name, seeds in holdout.items() if 0 in seeds}


def _cell(runs: list[dict], c: tuple[float, str]) -> str:
    return " / ".join(f"{sum(r[c][m] for r in runs) / len(runs):.3f}" for m in ("minADE", "minFDE"))


def effect(a: list[dict], b: list[dict], c: tuple[float, str]) -> str:
    return " / ".join(f"{d:+.3f} ± {se2:.3f}" for d, se2 in cell_effects(a, b, c))


def verdict(base: list[dict], full: list[dict]) -> tuple[bool, list[str]]:
    """The rule on the seeds of each: (full beats the base, the reasons it does not)."""
    why = []
    for m in ("minADE", "minFDE"):
        b, f = [r[(2.0, "top_1pct")][m] for r in base], [r[(2.0, "top_1pct")][m] for r in full]
        d, se2 = seed_effect(b, f)
        if not d > se2:
            why.append(f"Top 1 % {m} at 2 s: {d:+.3f} not beyond two standard errors ({se2:.3f})")
        elif d < 0.05 * sum(b) / len(b):
            why.append(f"Top 1 % {m} at 2 s: {d:+.3f} is less than 5 %")
        for h in (2.0, 6.0):
            d, se2 = seed_effect([r[(h, "all")][m] for r in base], [r[(h, "all")][m] for r in full])
            if d < -se2:
                why.append(f"All {m} at {h:g} s: full is worse by {-d:.3f} (two standard errors {se2:.3f})")
    return not why, why


def base_holdout(lr_root: Path, table6_root: Path, epochs: int) -> dict[str, dict[int, dict]]:
    """The base's hold-out records by setting: those at each lr, and its own schedule's (TABLE6_RUN) where recorded."""
    holdout = lr_only(at_schedule(holdout_records(lr_root, "base"), epochs))
    if not holdout:
        raise SystemExit(f"no hold-out records of the base at {epochs} epochs under {lr_root}")
    own = at_schedule(holdout_records(table6_root, "base"), epochs).get("")
    if own:
        holdout[TABLE6_RUN] = own
    return holdout


def val_runs(lr_root: Path, table6_root: Path, epochs: int = TABLE6_EPOCHS,
             seed: int | None = None) -> tuple[dict[str, list[dict]], dict[str, list[dict]]]:
    """({setting: the base's val cells per seed}, {"full, setting": the full model's}), each with TABLE6_RUN."""
    table6 = {s: v for s, v in seed_records(table6_root, epochs).items() if seed is None or s == seed}
    fulls = {f"full, {name}": runs
             for name, runs in sorted(lr_only(at_schedule(val_records(lr_root, "full", seed), epochs)).items())}
    fulls[f"full, {TABLE6_RUN}"] = [s["full"] for s in table6.values() if "full" in s]
    bases = dict(sorted(lr_only(at_schedule(val_records(lr_root, seed=seed), epochs)).items()))
    bases[TABLE6_RUN] = [s["base"] for s in table6.values() if "base" in s]
    return bases, fulls


def own_lr_pair(lr_root: Path, table6_root: Path, full_setting: str = "",
                epochs: int = TABLE6_EPOCHS) -> tuple[str, list[dict], list[dict]]:
    """(the base's hold-out choice, its val seeds, the full model's at `full_setting`): what the rule compares."""
    best = chosen_lr(base_holdout(lr_root, table6_root, epochs))
    bases, fulls = val_runs(lr_root, table6_root, epochs)
    return best, bases.get(best, []), fulls.get(f"full, {full_setting or TABLE6_RUN}", [])


def report(lr_root: Path, table6_root: Path, full_setting: str = "", epochs: int = TABLE6_EPOCHS,
           seed: int | None = None) -> str:
    """The hold-out choices, then the val table and the rule (val of `seed` alone if given: one seed's figures)."""
    holdout = base_holdout(lr_root, table6_root, epochs)
    best = chosen_lr(holdout)
    lines = ["Hold-out (scene hold-out of train), the base's best.pt at seed 0, minADE_10 / minFDE_10:", "",
             holdout_table(_seed0(holdout), sorted(holdout)), f"Chosen on the hold-out: {best}.", ""]
    fulls_holdout = full_holdout(lr_root, table6_root, epochs)
    if fulls_holdout:
        lines += ["The full model's best.pt at seed 0, at each lr recorded:", "",
                  holdout_table(fulls_holdout, sorted(fulls_holdout))]
        if TABLE6_RUN in fulls_holdout:
            lines += [f"Chosen on the hold-out for the full model: {chosen_lr(fulls_holdout)}.", ""]
    lines += ["Val, minADE_10 / minFDE_10, means over the seeds:", "",
              "| model | seeds | " + " | ".join(LABELS) + " |", "|---" * (2 + len(LABELS)) + "|"]
    bases, fulls = val_runs(lr_root, table6_root, epochs, seed)
    full_name = f"full, {full_setting or TABLE6_RUN}"
    full = fulls.get(full_name, [])
    rows = {f"base, {name}": runs for name, runs in bases.items()}
    rows.update(fulls)
    for name, runs in rows.items():
        if runs:
            lines.append(f"| {name} | {len(runs)} | " + " | ".join(_cell(runs, c) for c in CELLS) + " |")
    chosen = bases.get(best, [])
    if len(chosen) >= 2 and len(full) >= 2:
        wins, why = verdict(chosen, full)
        lines += ["", f"The base at {best} minus {full_name}, m (positive: full is better), ± two standard errors "
                  "(Welch):", "", "| " + " | ".join(LABELS) + " |", "|---" * len(LABELS) + "|",
                  "| " + " | ".join(effect(chosen, full, c) for c in CELLS) + " |"]
        lines += ["", f"{full_name} ({len(full)} seeds) against the base at {best} ({len(chosen)} seeds): " +
                  ("full beats it by the rule" if wins else "full does not beat it: " + "; ".join(why))]
    else:
        lines += ["", f"the base at {best} has {len(chosen)} val seed(s) and {full_name} {len(full)}; the rule needs "
                  "at least two of each"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("lr_root", type=Path, help="the base-at-each-lr records (docs/ablations/base-lr)")
    ap.add_argument("table6_root", type=Path, help="Table 6's records (docs/ablations)")
    ap.add_argument("--full", default="", help="the full run's settings as recorded ('' = Table 6's 4e-3 seeds)")
    ap.add_argument("--epochs", type=int, default=TABLE6_EPOCHS, help=f"the schedule (default {TABLE6_EPOCHS})")
    ap.add_argument("--seed", type=int, default=None, help="val figures of this seed alone")
    args = ap.parse_args(argv)
    print(report(args.lr_root, args.table6_root, args.full, args.epochs, args.seed))


if __name__ == "__main__":
    main()
