"""The paper's Tables 1-7 as markdown: our measured cells beside the paper's (tools/paper_tables.json).

A mixin of make_results.Builder: it reads self.eth / self.nus / self.abl (Report), self.paper, the run folders.
"""

from __future__ import annotations

from functools import cached_property

from results_inputs import (
    ABLATION_COMPONENTS,
    ABLATION_ORDER,
    ERROR_SUBSETS,
    NOT_RUN,
    RISK_SUBSETS,
    SCENES,
    STATE_SUBSETS,
    Report,
    ablation_settings,
    mean_pair,
    mean_std,
    pair,
    parse_benchmark,
    ppair,
    read_json,
    read_timings,
    seed_effect,
    table,
    val,
)

MODELS = ("amd", "cv", "kalman")


class PaperTables:
    def _eth_cells(self, col: str) -> list:
        """AMD, CV, Kalman cells of one ETH/UCY subset column, mean over the five scenes."""
        return [mean_pair([self.eth_scene(m, s, col) for s in SCENES]) for m in MODELS]

    def _nus_cells(self, horizon_s: float, col: str, k: int | None = None) -> list:
        """AMD, CV, Kalman cells of nuScenes val at one horizon and subset column (None where not run)."""
        return [self.nus.get(m, "val", horizon_s, col, k) if self.nus else None for m in MODELS]

    # --- Table 5
    def table5(self) -> str:
        p = self.paper["table5"]
        rows = []
        for scene in SCENES + ("avg",):
            if scene == "avg":
                cells = self._eth_cells("all")
            else:
                cells = [self.eth_scene(m, scene) for m in MODELS]
            rows.append([scene.upper() if scene != "avg" else "AVG", pair(cells[0]), ppair(p[scene]),
                         pair(cells[1]), pair(cells[2])])
        k = self.eth.k_of("amd") if self.eth and self.eth.has("amd") else 20
        return ("## Table 5: ETH/UCY, all samples per scene (minADE/minFDE at 4.8 s)\n\n"
                f"AMD: best of its K = {k} modes (minADE{k}/minFDE{k}); CV and Kalman predict one trajectory. "
                "AVG = mean of the five scenes.\n\n" +
                table(["scene", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"], rows))

    # --- Table 1
    def table1(self) -> str:
        p = self.paper["table1"]
        eth_rows = []
        for i, (label, col) in enumerate(ERROR_SUBSETS):
            cells = self._eth_cells(col)
            eth_rows.append([label, pair(cells[0]), ppair(p["eth-ucy"][i]), pair(cells[1]), pair(cells[2])])
        nus_rows = []
        for i, (label, col) in enumerate(ERROR_SUBSETS):
            cells = self._nus_cells(2.0, col)
            nus_rows.append([label, pair(cells[0]), ppair(p["nuscenes"][i]), pair(cells[1]), pair(cells[2])])
        cols = ["subset", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"]
        return ("## Table 1: long tail by prediction error (minADE/minFDE)\n\n"
                "Top k% = the k% of samples with the largest Kalman-filter FDE (`amd label-tail`), per test part; "
                "Rest = all but the Top 5%. Best of each model's K modes.\n\n"
                "**ETH/UCY** at 4.8 s, mean over the five scenes (as the paper: its Table 1 'All' equals its Table 5 "
                "AVG):\n\n" + table(cols, eth_rows) +
                "\n**nuScenes** val at 2 s (the paper's Table 1 horizon; Top k% ranked by the Kalman FDE at 2 s):\n\n"
                + table(cols, nus_rows))

    # --- Tables 2 and 3
    def _horizon_table(self, key: str, subsets, title: str) -> str:
        p = self.paper[key]
        rows = []
        for h in ("2", "4", "6"):
            for i, (label, col) in enumerate(subsets):
                cells = self._nus_cells(float(h), col)
                n = cells[0]["n"] if cells[0] else (cells[1]["n"] if cells[1] else "")
                rows.append([h, label, n, pair(cells[0]), ppair(p[h][i]), pair(cells[1]), pair(cells[2])])
        return (f"## {title}\n\n" +
                table(["horizon (s)", "subset", "samples", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"],
                      rows))

    def table2(self) -> str:
        return self._horizon_table("table2", RISK_SUBSETS, "Table 2: nuScenes val, risk (lowest time-to-collision) "
                                                           "subsets (minADE/minFDE)")

    def table3(self) -> str:
        return self._horizon_table("table3", STATE_SUBSETS, "Table 3: nuScenes val, vehicle-state subsets "
                                                            "(minADE/minFDE)")

    # --- Table 4
    def table4(self) -> str:
        p = self.paper["table4"]
        rows = []
        for label, metric, k in (("minADE_5", "minADE", 5), ("minADE_10", "minADE", 10), ("minFDE_1", "minFDE", 1),
                                 ("MR_5", "MR", 5)):
            cells = self._nus_cells(6.0, "all", k)
            rows.append([label, val(cells[0], metric), f"{p[label]:.2f}", val(cells[1], metric), val(cells[2], metric)])
        has = self.nus and self.nus.has("amd")
        n = self.nus.samples("amd", "val") if has else NOT_RUN
        ranked = f" Modes ranked {self.nus.ranking('amd')} (docs/evaluate.md)." if has else ""
        return ("## Table 4: nuScenes val, all samples at 6 s\n\n"
                f"Samples: {n}.{ranked} MR_5: all of the 5 first modes miss "
                "(max point-wise error > 2 m), as nuscenes-devkit. A one-mode baseline's minADE_5 is its ADE.\n\n" +
                table(["metric", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"], rows))

    # --- Table 6
    def table6(self) -> str:
        p = self.paper["table6"]
        split = self.abl_dir.name if self.abl_dir else "?"
        runs = self.ablation_runs
        cols = ["model", "TA MoCo IC DCL"]
        for label, _ in ERROR_SUBSETS:
            cols += [f"{label} (ours)", f"{label} (paper)"]
        rows = []
        for letter, ablation in ABLATION_ORDER:
            row = [f"{letter} {ablation}", ABLATION_COMPONENTS[ablation]]
            for i, (_, col) in enumerate(ERROR_SUBSETS):
                row += [mean_std(self.ablation_results(ablation, col)), ppair(p[letter][i])]
            rows.append(row)
        for base in ("cv", "kalman"):
            if self.abl and self.abl.has(base):
                row = [f"{base.upper() if base == 'cv' else 'Kalman'} (ours)", "-"]
                for _, col in ERROR_SUBSETS:
                    row += [pair(self.abl.get(base, f"{split}/test", self._horizon(self.abl, 4.8), col)), "-"]
                rows.append(row)
        sched = read_json(self.abl_dir / "schedule.json") if self.abl_dir else {}
        seeds = ", ".join(str(seed) for seed, _ in runs)
        settings = ablation_settings(sched)
        s = (f"{sched['epochs']} epochs x {sched['limit_train'] or 'all'} training samples"
             + (f", `amd train` settings `{settings}`" if settings else "")
             + f", seed(s) {seeds}, for every variant; amdcli at {str(sched.get('commit', 'unknown'))[:7]}"
             if sched else NOT_RUN)
        many = ("; a cell is mean±std (sample std) over the seeds" if len(runs) > 1 else "")
        return ("## Table 6: ablations (minADE/minFDE, best of 20)\n\n"
                f"Ours: ETH/UCY {split} (train {split}/train, best.pt on {split}/val, report on {split}/test, "
                f"{self._horizon(self.abl, 4.8):g} s), the same schedule for each variant ({s}{many}). The paper's "
                "ablation is on nuScenes at 2 s, so its column is a different data set: compare the ordering of the "
                "variants, not the values.\n\n" + table(cols, rows) + self.table6_effects())

    def table6_effects(self) -> str:
        """Each component's effect (the variant without it minus full) against the spread between seeds."""
        n = len(self.ablation_runs)
        if n < 2:
            return ""
        cols = ["removed", "variant", "Δ All minADE", "Δ All minFDE", "Δ Top 1% minADE", "Δ Top 1% minFDE"]
        rows = []
        for (letter, ablation), removed in zip(ABLATION_ORDER, ("TA, MoCo, IC, DCL", "TA", "MoCo", "IC", "DCL")):
            row = [removed, f"{letter} {ablation}"]
            for col in ("all", "top_1pct"):
                variant, full = self.ablation_results(ablation, col), self.ablation_results("full", col)
                for metric in ("minADE", "minFDE"):
                    if min(len(variant), len(full)) < 2 or not all(r.get("n") for r in variant + full):
                        row.append(NOT_RUN)
                        continue
                    d, two_se = seed_effect([r[metric] for r in variant], [r[metric] for r in full])
                    row.append(f"{d:+.3f} ± {two_se:.3f}" + (" **yes**" if abs(d) > two_se else " no"))
            rows.append(row)
        return ("\nEffect of each component over the seeds: Δ = the variant's mean minus the full model's (m; positive: "
                "the component helps), ± two standard errors of that difference (Welch, sample std of each over its "
                f"seeds, {n} seeds); **yes** where |Δ| exceeds it, i.e. the effect is larger than the spread between "
                "seeds.\n\n" + table(cols, rows))

    @cached_property
    def ablation_runs(self) -> list[tuple[int, Report]]:
        """(seed, report) of every seed's ablation runs: the ablation folder itself, then its -seed<S> siblings
        (read once: every Table 6 cell looks them up)."""
        if not self.abl:
            return []
        return [(int(read_json(self.abl_dir / "schedule.json").get("seed", 0)), self.abl), *self.seed_reports()]

    def ablation_results(self, ablation: str, col: str) -> list[dict]:
        """One `col` record of `ablation` on the split's test part per seed that has run it."""
        split, found = self.abl_dir.name if self.abl_dir else "?", []
        for _, rep in self.ablation_runs:
            model = rep.model_for_ablation(ablation)
            r = rep.get(model, f"{split}/test", self._horizon(rep, 4.8), col) if model else None
            if r:
                found.append(r)
        return found

    def seed_reports(self) -> list[tuple[int, Report]]:
        """(seed, report) of the ablation runs with other seeds (OUT/ablations/<split>-seed<S>/report)."""
        if not self.abl_dir:
            return []
        found = []
        for d in self._seed_dirs():
            rep = Report.load(d / "report" / "report.json")
            if rep is not None and d.name.rsplit("-seed", 1)[1].isdigit():
                found.append((int(d.name.rsplit("-seed", 1)[1]), rep))
        return found

    # --- Table 7
    def table7(self) -> str:
        p = self.paper["table7"]
        bench = parse_benchmark(self.nus_dir / "benchmark_predict.txt" if self.nus_dir else None)
        rows = [[name, f"{ms:g}", "paper (GPU)"] for name, ms in p.items() if not name.startswith("_")]
        if "AMD" in bench:
            a, c = bench["AMD"], bench["CV"]
            rows.append(["AMD (ours), batch 1", f"{a['median_ms']:.2f} (p95 {a['p95_ms']:.2f})",
                         "this CPU, 1 thread"])
            batched = f"{1000 / a['throughput']:.3f} per scene ({a['throughput']:,.0f} scenes/s)"
            rows.append(["AMD (ours), batched", batched, "this CPU, 1 thread"])
            rows.append(["CV (ours), batch 1", f"{c['median_ms']:.3f}", "this CPU, 1 thread"])
        else:
            rows.append(["AMD (ours)", NOT_RUN, "this CPU"])
        real = [t for t in read_timings(self.nus_dir) if t[0] == "predict amd val"]
        n = self.nus.samples("amd", "val") if self.nus and self.nus.has("amd") else 0
        if real and n:
            whole = f"{1000 * real[-1][1] / n:.2f} per scene ({n} scenes in {real[-1][1]:.0f} s incl. start-up and I/O)"
            rows.append(["`amd predict` on nuScenes val, whole command", whole, "this CPU, 1 thread"])
        setup = bench.get("setup", "")
        return ("## Table 7: inference time per scene\n\n"
                "Ours: `benchmarks/predict.py --threads 1` (run by `tools/reproduce.sh nuscenes`) on synthetic "
                f"nuScenes-sized scenes ({setup or 'default ModelConfig, K = 10'}), on this shared 2-core CPU. "
                "The paper's figures are GPU times.\n\n" + table(["model", "ms per scene", "where"], rows))
