"""docs/results.md's sections on AMD's components on nuScenes, from the records kept in git under docs/ablations
(tools/ablations_nuscenes.sh --record) and docs/figures: Table 6 at 12 and 40 epochs, the own-lr comparisons,
Table 8, the 40-epoch screens of the paper's readings, Fig. 4.

A mixin of make_results.Builder (self.abl_dir: the univ ablations folder, whose parent holds the records).
"""

from __future__ import annotations

import json
from pathlib import Path

from results_inputs import read_json

# the full model's setting in its own-lr comparison: its seed-0 hold-out at 2e-3 beat its 4e-3 (docs/experiments.md)
FULL_AT_OWN_LR = "optim.lr=2e-3"

# the table above as a figure (tools/table6_figure.py, drawn again with the section), under docs/
FIGURE6_PNG = "figures/table6-nuscenes-e40.png"
FIGURE6 = ("\nThe same as a figure, each variant as % above the full model beside the paper's Table 6 likewise "
           "(`.venv/bin/python tools/table6_figure.py docs/ablations/e40-lr --epochs 40 --settings optim.lr=2e-3 "
           f"--out docs/{FIGURE6_PNG}`):\n\n"
           f"![Table 6 on nuScenes at 40 epochs, each variant above the full model]({FIGURE6_PNG})\n")


class NuscenesAblationSections:
    def table6_nuscenes(self) -> str:
        """Table 6 on nuScenes from the recorded seeds beside the univ ablations (tools/table6_nuscenes.py)."""
        from table6_nuscenes import TABLE6_EPOCHS, seed_records, table

        root = self.abl_dir.parent if self.abl_dir else None
        seeds = seed_records(root, TABLE6_EPOCHS) if root is not None else {}
        if not seeds:
            return ""
        sched = read_json(next(root.glob("nuscenes-seed*")) / "schedule.json")
        return ("## Table 6 on nuScenes: ablations (minADE/minFDE over all 10 modes, val)\n\n"
                f"Each variant trained from scratch on nuScenes train less its scene hold-out for {sched['epochs']} "
                "epochs (best.pt on the hold-out), one process of one thread, every variant at the nuScenes default "
                "peak lr of 4e-3 (chosen on the full model; the next section gives the base and the full model each "
                "their own), scored once on val by `amd evaluate` at 2 s and 6 s, the Top 1-5 % by the Kalman FDE at "
                "2 s; a cell is mean±std over the seeds recorded in docs/ablations/nuscenes-seedS "
                "(`tools/ablations_nuscenes.sh RAW OUT --seed S --variants V --record docs/ablations`). The paper's "
                "Table 6 at 2 s: A 1.55/2.41, E 1.45/2.02, F 1.08/1.66 on its Top 1 %.\n\n" + table(seeds))

    def table6_nuscenes_e40(self) -> str:
        """Table 6's base and full on nuScenes at 40 epochs (docs/ablations/e40), with their hold-out curves."""
        from holdout_curves import curves, table as curve_table
        from table6_nuscenes import seed_records, table

        root = self.abl_dir.parent / "e40" if self.abl_dir else None
        seeds = seed_records(root, 40) if root is not None and root.is_dir() else {}
        if not seeds:
            return ""
        return ("## Table 6 on nuScenes at 40 epochs: base and full (minADE/minFDE over all 10 modes, val)\n\n"
                "As Table 6 above, for 40 epochs instead of 12: the hold-out curve flattens near 40 (docs/experiments.md "
                "\"Schedules\"), so this asks whether the full model's lead over the base lasts or only comes sooner. "
                "Recorded in docs/ablations/e40/nuscenes-seedS-V (`tools/ablations_nuscenes.sh RAW OUT --seed S "
                "--epochs 40 --variants V --record docs/ablations/e40 --tag V`); the differences need two seeds of "
                "each.\n\n" + table(seeds) + "\nHold-out minADE_10 by epoch, mean over the seeds, and the best epoch "
                "of each seed (`.venv/bin/python tools/holdout_curves.py docs/ablations/e40`):\n\n"
                + curve_table(curves(root), [12, 20, 30, 40]) + "\n")

    def table6_nuscenes_lr(self) -> str:
        """Table 6's base and full on nuScenes, each at the peak lr its own hold-out chose (docs/ablations/base-lr)."""
        from base_lr import report

        root = self.abl_dir.parent / "base-lr" if self.abl_dir else None
        if root is None or not root.is_dir():
            return ""
        return ("## Table 6 on nuScenes at each model's own lr: base and full (12 epochs, val)\n\n"
                "Every Table 6 run above trains at the peak lr of 4e-3, chosen on the full model at 5 epochs. Here "
                "the base and the full model each get the lr (1e-3, 2e-3 or 4e-3) that their own seed-0 run scores "
                "best at on the scene hold-out of train, then 3 seeds at it, scored on val as Table 6 is "
                "(docs/experiments.md, \"The base at its own peak lr\"; `tools/ablations_nuscenes.sh RAW OUT --seed S "
                "--variants V --set optim.lr=L --record docs/ablations/base-lr --tag TAG`, then `.venv/bin/python "
                f"tools/base_lr.py docs/ablations/base-lr docs/ablations --full {FULL_AT_OWN_LR}`). The full "
                "model's 4e-3 run at seed 0 scores 1.145 on the hold-out's All minADE_10 at 6 s (docs/experiments.md, "
                "screen 1), so the full model is compared at 2e-3, where its seed 0 scores lower.\n\n"
                + report(root, self.abl_dir.parent, FULL_AT_OWN_LR) + "\n")

    def table6_nuscenes_e40_lr(self) -> str:
        """Base and full at 40 epochs, each at the lr its own seed-0 hold-out chose (docs/ablations/e40-lr)."""
        from base_lr import chosen_full, report
        from diagnostics_nuscenes import table as diagnostics_table
        from holdout_curves import curves, table as curve_table

        root = self.abl_dir.parent / "e40-lr" if self.abl_dir else None
        if root is None or not root.is_dir():
            return ""
        e40 = root.parent / "e40"
        full = chosen_full(root, e40, 40)
        return ("## Table 6 on nuScenes at 40 epochs, each at its own lr: base and full (val)\n\n"
                "As the 12-epoch comparison above, at 40 epochs: each model trains at the lr of {2e-3, 4e-3} whose "
                "seed-0 run scores lower on the hold-out's All minADE_10 at 6 s (the 4e-3 runs are the 40-epoch "
                "Table 6 records above), then 3 seeds at it (docs/experiments.md, \"Table 6 on nuScenes at 40 "
                "epochs, each at its own lr\"; `tools/ablations_nuscenes.sh RAW OUT --seed S --epochs 40 --variants V "
                "--set optim.lr=2e-3 --record docs/ablations/e40-lr --tag V-lr2e-3`, then `.venv/bin/python "
                f"tools/base_lr.py docs/ablations/e40-lr docs/ablations/e40 --epochs 40{' --full ' + full if full else ''}`"
                ").\n\n" + report(root, e40, full, 40) + "\nHold-out minADE_10 by epoch at 2e-3 "
                "(`.venv/bin/python tools/holdout_curves.py docs/ablations/e40-lr`):\n\n"
                + curve_table(curves(root), [12, 20, 30, 40]) + "\n" + self._e40_lr_variants(root)
                + "\nWhat the components did, from each run's metrics.csv (docs/data-format.md defines each column), "
                "mean over the seeds at epochs 12 and 40 (`.venv/bin/python tools/diagnostics_nuscenes.py "
                "docs/ablations/e40-lr`):\n\n" + diagnostics_table(root, [12, 40]))

    @staticmethod
    def _e40_lr_variants(root: Path) -> str:
        """All of Table 6's variants at 40 epochs and 2e-3, once one beyond base and full is recorded."""
        from table6_figure import draw, figure_title, points
        from table6_nuscenes import seed_records, table

        seeds = seed_records(root, 40, "optim.lr=2e-3")
        if not {name for s in seeds.values() for name in s} - {"base", "full"}:
            return ""
        draw(points(seeds), root.parent.parent / FIGURE6_PNG, figure_title(seeds))
        return ("\nThe other variants at the same lr and schedule (docs/experiments.md, plan for the other four "
                "variants at 40 epochs; a component acts where removing it makes the Top 1 % at 2 s worse by more "
                "than two standard errors on minADE and minFDE), `.venv/bin/python tools/table6_nuscenes.py "
                "docs/ablations/e40-lr --epochs 40 --settings optim.lr=2e-3`:\n\n" + table(seeds) + FIGURE6)

    def table8_nuscenes(self) -> str:
        """Table 8 on nuScenes from the records made with extra settings (tools/table8_nuscenes.py)."""
        from table8_nuscenes import setting_records, table

        root = self.abl_dir.parent if self.abl_dir else None
        if root is None or not setting_records(root):
            return ""
        return ("## Table 8 on nuScenes: loss weights and momenta (minADE/minFDE over all 10 modes, val)\n\n"
                "The paper's sensitivity table at Table 6's schedule and scoring, each setting trained as the full "
                "model with `--set` (`tools/ablations_nuscenes.sh RAW OUT --seed S --variants full --set KEY=VALUE ... "
                "--record docs/ablations --tag table8-...`), beside Table 6's full seeds; a setting's seeds as "
                "mean ± std. The paper's best is lambda1 = 1, lambda2 = 0.1 with momenta 0.95 / 0.99 / 0.999 (its "
                "defaults, and ours).\n\n" + table(root))

    def table8_nuscenes_e40_lr(self) -> str:
        """Table 8 at Table 6's 40-epoch schedule and lr (docs/ablations/e40-lr), once a cell is recorded."""
        from table8_nuscenes import cells, departures, table

        root = self.abl_dir.parent / "e40-lr" if self.abl_dir else None
        if root is None or not root.is_dir() or not cells(root, 40, "optim.lr=2e-3"):
            return ""
        return ("## Table 8 on nuScenes at 40 epochs and 2e-3: loss weights and momenta (val)\n\n"
                "As Table 8 above, at the schedule and lr of the 40-epoch Table 6 (docs/experiments.md, plan for "
                "Table 8 at 40 epochs): each cell the full model with its `--set`, seed 0, beside full's seeds "
                "(`tools/ablations_nuscenes.sh RAW OUT --seed 0 --epochs 40 --variants full --set optim.lr=2e-3 --set "
                "KEY=VALUE ... --record docs/ablations/e40-lr --tag table8-...`, then `.venv/bin/python "
                "tools/table8_nuscenes.py docs/ablations/e40-lr --epochs 40 --settings optim.lr=2e-3`). One seed a "
                "cell, as in the paper: read it against full's spread between seeds.\n\n"
                + table(root, 40, "optim.lr=2e-3") + "\nEach cell's figures beyond two standard errors of its "
                "difference from full (full's std standing in for a one-seed cell's own; the rule in "
                "docs/experiments.md, written before the last cells were in):\n\n"
                + "\n".join(departures(root, 40, "optim.lr=2e-3")) + "\n")

    def screens_nuscenes_e40(self) -> str:
        """The two readings screened at 40 epochs and 2e-3 on the hold-out (docs/ablations/e40-screens)."""
        from holdout_choice import holdout_records, seed_means, table, verdict
        from table8_nuscenes import beyond

        root = self.abl_dir.parent if self.abl_dir else None
        names = sorted(holdout_records(root / "e40-screens")) if root is not None else []
        if not names:
            return ""
        incumbent = "epochs=40 optim.lr=2e-3"
        records = holdout_records(root)
        lines = []
        for name in names:
            wins, why = verdict(seed_means(records[name]), seed_means(records[incumbent]))
            lines.append(f"- {beyond(name, incumbent)}: " + ("passes the screen" if wins else
                                                             "does not pass: " + "; ".join(why)))
        return ("## The two readings at 40 epochs and 2e-3: hold-out screens (minADE_10 / minFDE_10)\n\n"
                "Each reading of the paper (docs/model.md \"Two views\", \"Pseudo-labels\") trained as the full model "
                "at Table 6's 40-epoch schedule and lr, seed 0 first (one that passes there gets seeds 1 and 2), and "
                "judged on the scene hold-out of train against full's seeds by the screens' rule on seed means, "
                "written before the runs (docs/experiments.md, \"The two readings "
                "at 40 epochs\"; `.venv/bin/python tools/holdout_choice.py docs/ablations --incumbent "
                f"\"{incumbent}\" --challenger \"{incumbent} SETTINGS\"`).\n\n"
                + table(records, [incumbent] + names) + "\n" + "\n".join(lines) + "\n")

    def reproduces_nuscenes(self) -> str:
        """What of AMD's tail claim reproduces: each Table 6 run set on nuScenes read by Table 6's rule."""
        from base_lr import cell_effects, chosen_full, effect, own_lr_pair, verdict
        from table6_nuscenes import ORDER, TABLE6_EPOCHS, seed_records

        root = self.abl_dir.parent if self.abl_dir else None
        if root is None or not seed_records(root, TABLE6_EPOCHS):
            return ""
        top1 = (2.0, "top_1pct")

        def lr(setting: str) -> str:          # "optim.lr=2e-3" -> "2e-3"; Table 6's own runs are at 4e-3
            return setting.replace("optim.lr=", "") if setting.startswith("optim.lr=") else "4e-3"

        def variants(seeds: dict) -> dict[str, list[dict]]:
            return {ab: [s[ab] for s in seeds.values() if ab in s] for _, ab in ORDER}

        sets = [("12 epochs, both at 4e-3 (Table 6)", variants(seed_records(root, TABLE6_EPOCHS)))]
        if (root / "base-lr").is_dir():
            best, base, full = own_lr_pair(root / "base-lr", root, FULL_AT_OWN_LR)
            sets.append((f"12 epochs, each at its own lr (base {lr(best)}, full {lr(FULL_AT_OWN_LR)})",
                         {"base": base, "full": full}))
        if (root / "e40").is_dir():
            sets.append(("40 epochs, both at 4e-3", variants(seed_records(root / "e40", 40))))
        if (root / "e40-lr").is_dir():
            setting = chosen_full(root / "e40-lr", root / "e40", 40)
            best, base, full = own_lr_pair(root / "e40-lr", root / "e40", setting, 40)
            runs = variants(seed_records(root / "e40-lr", 40, setting)) if setting else {}
            runs.update(base=base, full=full)
            sets.append((f"40 epochs, each at its own lr (base {lr(best)}, full {lr(setting)})", runs))
        rows, met, judged = [], 0, 0
        for name, runs in sets:
            base, full = runs.get("base", []), runs.get("full", [])
            if len(base) < 2 or len(full) < 2:
                rows.append(f"| {name} | {len(base)} / {len(full)} | needs two seeds of each | | |")
                continue
            wins, _ = verdict(base, full)
            met, judged = met + wins, judged + 1
            removals = [ab for _, ab in ORDER[1:-1] if runs.get(ab)]          # noTA ... noDCL with a record
            seeded = [ab for ab in removals if len(runs[ab]) >= 2]
            effects = {ab[2:]: cell_effects(runs[ab], full, top1) for ab in seeded}   # the component removed
            helps = [c for c, e in effects.items() if all(d > se2 for d, se2 in e)]
            hurts = [c for c, e in effects.items() if all(d < -se2 for d, se2 in e)]
            if seeded:
                parts = (f"helps: {', '.join(helps) or 'none'}; hurts: {', '.join(hurts) or 'none'} (of "
                         f"{', '.join(effects)} at 2 seeds or more)")
            else:
                parts = "no variant at 2 seeds yet" if removals else "A and F only"
            rows.append(f"| {name} | {len(base)} / {len(full)} | {effect(base, full, top1)} | "
                        f"{'yes' if wins else 'no'} | {parts} |")
        return ("## AMD's components on nuScenes: what reproduces\n\n"
                "The paper's claim, and the target of this project: the full model (F) below the base (A) on val's "
                "Top 1 % at 2 s, on minADE_10 and on minFDE_10, by more than two standard errors of the difference "
                "(Welch, over the seeds) and by at least 5 %, and not worse on All at 2 s and 6 s by more than two "
                "standard errors (`tools/base_lr.py`'s rule). Each Table 6 run set below read by that rule; a "
                "component (TA, MoCo, IC, DCL) helps where removing it makes that Top 1 % worse than the full model "
                "by more than two standard errors on both figures, and hurts where it makes it better by as much. "
                "The paper: A 1.55 / 2.41, F 1.08 / 1.66 (A minus F +0.47 / +0.75).\n\n"
                "| Table 6 run set | seeds A / F | A minus F, Top 1 % @ 2 s (minADE / minFDE, ± 2 SE) | target met "
                "| single components (Top 1 % @ 2 s, beyond 2 SE) |\n|---|---|---|---|---|\n" + "\n".join(rows)
                + f"\n\nThe target is met in {met} of the {judged} run sets with two seeds or more of A and F. "
                "Where a component acts by its diagnostics (the motion pseudo-labels give DCL a tail to weigh) but "
                "not on the tail's figures, the screens section below says so; docs/experiments.md holds the "
                "diagnostics and why each reading was tried.\n")

    def fig4_nuscenes(self) -> str:
        """The paper's Fig. 4 on nuScenes (tools/fig4_nuscenes.py), at Table 6's 12 epochs and at 40, from the
        records beside each figure (docs/figures/fig4-nuscenes[-e40].json)."""
        figures = Path(__file__).resolve().parents[1] / "docs" / "figures"
        records = [(figures / f"fig4-nuscenes{tag}.json", when) for tag, when in
                   (("", "Table 6's 12 epochs at 4e-3"), ("-e40", "40 epochs at 2e-3"))]
        records = [(r, when) for r, when in records if r.is_file()]
        if not records:
            return ""
        text = ("## Fig. 4 on nuScenes: the feature space (val)\n\n"
                "t-SNE of the features the contrastive losses act on (`model.encode`), for the Table 6 runs of one "
                "seed, coloured by the Top k % tiers; the Top 5 % silhouette against the rest (cosine, in feature "
                "space: 0 where the tail mixes with the rest) and the NMI of a k-means of the features (k = 20) with "
                "the Top 5 % tag measure what the picture shows. The paper's Fig. 4 shows the full model separating "
                "head and tail and noMoCo dispersing the tail; the silhouettes below say how far that holds here "
                "(docs/experiments.md, Table 6 on nuScenes).\n")
        for record, when in records:
            data = json.loads(record.read_text())
            png = record.with_suffix(".png").name
            rows = [f"| {name} | {p['silhouette_top5']:+.3f} | {p['nmi_top5']:.3f} |"
                    for name, p in data["panels"].items()]
            text += (f"\n### At {when}\n\n`.venv/bin/python tools/fig4_nuscenes.py "
                     + " ".join([data["part"], *data["runs"]]) + f" --out docs/figures/{png}`.\n\n"
                     f"![t-SNE of full, noMoCo and noDCL on nuScenes val, {when}](figures/{png})\n\n"
                     "| run | Top 5 % silhouette | k-means NMI with Top 5 % |\n|---|---|---|\n" + "\n".join(rows) + "\n")
        return text
