"""The narrative sections of docs/results.md: headline, learning curve (table + figure), schedule and wall
times, and the discussion, every number in them computed from the runs' files.

A mixin of make_results.Builder, like results_tables.PaperTables.
"""

from __future__ import annotations

import re
from pathlib import Path

from results_inputs import (
    ABLATION_ORDER,
    ERROR_SUBSETS,
    NOT_RUN,
    SCENES,
    Report,
    fmt_s,
    mean_pair,
    pair,
    parse_benchmark,
    ppair,
    read_config,
    read_metrics,
    read_timings,
    table,
    val,
)


def _epoch_reports(out: Path | None) -> list[tuple[int, Report]]:
    """(epochs, report) for every OUT/report-epochs<N>/report.json."""
    found = []
    for d in (out.glob("report-epochs*") if out and out.is_dir() else []):
        rep = Report.load(d / "report.json")
        if rep is not None and d.name[len("report-epochs"):].isdigit():
            found.append((int(d.name[len("report-epochs"):]), rep))
    return found


class Narrative:
    # --- learning curve and schedule
    def curve_figure(self) -> str:
        """docs/results-learning-curve.png: val minADE20/minFDE20 against epoch per ETH/UCY split."""
        curves = {s: read_metrics(self.eth_dir / "runs" / s) for s in SCENES} if self.eth_dir else {}
        curves = {s: c for s, c in curves.items() if c}
        if not curves:
            return ""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        for (metric, idx), ax in zip((("val_min_ade", 0), ("val_min_fde", 1)), axes):
            for i, (s, c) in enumerate(curves.items()):
                ax.plot([r["epoch"] for r in c], [r[metric] for r in c], "o-", color=f"C{i}", label=f"{s} (ours, val)")
            for n, _ in sorted(_epoch_reports(self.eth_dir), key=lambda t: t[0])[:-1]:
                ax.axvline(n + 0.5, color="grey", ls=":", lw=1)
                ax.text(n + 0.55, ax.get_ylim()[1], "--resume, longer\nschedule", fontsize=6, va="top", color="grey")
            ax.set_xlabel("epoch")
            ax.xaxis.get_major_locator().set_params(integer=True)
            ax.set_ylabel(("minADE20" if idx == 0 else "minFDE20") + " (m)")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.suptitle("ETH/UCY learning curves: each split's val part after every epoch (metrics.csv); val scenes "
                     "differ from the test scene", fontsize=9)
        fig.tight_layout()
        path = self.out.parent / (self.out.stem + "-learning-curve.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return f"\n![learning curve]({path.name})\n"

    def test_curve(self) -> str:
        """Test figures after each schedule that was run (OUT/report-epochs<N>, kept by reproduce.sh)."""
        parts = []
        eth = sorted(_epoch_reports(self.eth_dir), key=lambda t: t[0])
        if len(eth) >= 1:
            rows = []
            for n, rep in eth:
                def avg(model, col, rep=rep):
                    return mean_pair([rep.get(model, f"{s}/test", self.eth_h, col) for s in SCENES])
                rows.append([n, pair(avg("amd", "all")), pair(avg("amd", "top_1pct")), pair(avg("cv", "all")),
                             pair(avg("cv", "top_1pct"))])
            parts.append("ETH/UCY test figures after each schedule (mean of the five scenes, `report-epochs<N>/` "
                         "of each length):\n\n" + table(["epochs", "AMD All", "AMD Top 1%", "CV All", "CV Top 1%"],
                                                         rows))
        nus = sorted(_epoch_reports(self.nus_dir), key=lambda t: t[0])
        if len(nus) >= 1:
            rows = []
            for n, rep in nus:
                g = lambda k, rep=rep: rep.get("amd", "val", 6.0, "all", k)
                rows.append([n, val(g(5), "minADE"), val(g(10), "minADE"), val(g(1), "minFDE"), val(g(5), "MR"),
                             pair(rep.get("amd", "val", 2.0, "top_1pct"))])
            parts.append("\nnuScenes val after each schedule (6 s; Top 1% at 2 s):\n\n" +
                         table(["epochs", "minADE_5", "minADE_10", "minFDE_1", "MR_5", "Top 1% (2 s)"], rows))
        return "\n".join(parts)

    def learning_curve(self) -> str:
        parts = ["## Learning curve: where the remaining gap comes from\n", self.test_curve()]
        if self.eth_dir:
            curves = {s: read_metrics(self.eth_dir / "runs" / s) for s in SCENES}
            n = max((len(c) for c in curves.values()), default=0)
            if n:
                rows = [[e + 1] + [f"{c[e]['val_min_ade']:.3f}/{c[e]['val_min_fde']:.3f}" if e < len(c) else "-"
                                   for c in curves.values()] for e in range(n)]
                limit = read_config(self.eth_dir / "runs" / next(s for s in curves if curves[s]))["data"]["limit_val"]
                parts.append(f"ETH/UCY: minADE20/minFDE20 on {limit or 'all'} evenly spaced samples of each split's "
                             "val part after every epoch (`metrics.csv` of each run, columns val_min_ade / "
                             "val_min_fde). The val part holds held-out windows of the training scenes, not the "
                             "left-out test scene, so its errors are lower than Table 5's test figures; what it "
                             "shows is the trend:\n\n" + table(["epoch"] + [s.upper() for s in curves], rows) +
                             self.curve_figure())
                earlier = sorted(n for n, _ in _epoch_reports(self.eth_dir))[:-1]
                if earlier:
                    parts.append(f"\nThe dotted line{'s' if len(earlier) > 1 else ''} after epoch "
                                 f"{', '.join(map(str, earlier))}: the runs were continued there with a longer "
                                 "schedule (`--resume`); the cosine learning-rate schedule is re-spread over the new "
                                 "total, so the learning rate rises again and the error bumps up for an epoch before "
                                 "it goes on falling.\n")
                gains = []
                for s, c in curves.items():
                    if len(c) >= 2:
                        gains.append((s, c[-2]["val_min_ade"] - c[-1]["val_min_ade"], c[0]["val_min_ade"],
                                      c[-1]["val_min_ade"]))
                if gains:
                    text = "; ".join(f"{s}: {a0:.3f} → {a1:.3f} (last epoch {-g:+.3f})" for s, g, a0, a1 in gains)
                    still = sum(g > 0 for _, g, _, _ in gains)
                    parts.append(f"\nFirst → last epoch val minADE: {text}. In {still} of {len(gains)} splits the "
                                 "last epoch still improved on the one before.\n")
        if self.nus_dir:
            c = read_metrics(self.nus_dir / "runs" / "nuscenes")
            if c:
                rows = [[int(r["epoch"]), f"{r['total']:.3f}", f"{r['target']:.3f}", f"{r['reg']:.3f}",
                         f"{r['samples_per_s']:.0f}"] for r in c]
                parts.append("\nnuScenes (no validation part: val is the test set): training loss per epoch "
                             "(`metrics.csv`: total, L_target = winner's ADE in m, L_reg):\n\n" +
                             table(["epoch", "total", "L_target", "L_reg", "samples/s"], rows))
        if len(parts) == 1:
            parts.append(NOT_RUN + "\n")
        return "\n".join(parts)

    def _run_dirs(self) -> list[Path]:
        dirs = [self.eth_dir / "runs" / s for s in SCENES] if self.eth_dir else []
        dirs += [self.nus_dir / "runs" / "nuscenes"] if self.nus_dir else []
        return dirs + ([self.abl_dir / a for _, a in ABLATION_ORDER] if self.abl_dir else [])

    def schedule(self) -> str:
        lines = ["## Schedule, wall time, seeds\n"]
        rows = []
        timings = {}
        for d in (self.eth_dir, self.nus_dir):
            for name, seconds, cmd in read_timings(d):
                timings.setdefault(name, []).append((seconds, cmd))
        groups = [("ETH/UCY", self.eth_dir, [(s, f"train {s}") for s in SCENES], True),
                  ("nuScenes", self.nus_dir, [("nuscenes", "train nuscenes")], True)]
        if self.abl_dir:
            groups.append((f"ablations ({self.abl_dir.name})", self.abl_dir,
                           [(a, f"ablation {a}") for _, a in ABLATION_ORDER], False))
            for d in self._seed_dirs():
                seed = d.name.rsplit("-seed", 1)[1]
                variants = [a for _, a in ABLATION_ORDER if (d / a / "config.toml").is_file()]
                groups.append((f"ablations ({d.name})", d, [(a, f"ablation {a} seed {seed}") for a in variants], False))
        for label, d, runs, in_runs in groups:
            if not d:
                continue
            for name, step in runs:
                run = d / "runs" / name if in_runs else d / name
                cfg, met = read_config(run), read_metrics(run)
                if not cfg:
                    rows.append([label, name, NOT_RUN, "", "", "", "", "", ""])
                    continue
                m = cfg.get("model", {})
                cmds = timings.get(step, [])
                sessions = ", ".join(re.search(r"--epochs (\d+)", c).group(1)
                                     + (" (--resume)" if "--resume" in c else "")
                                     for _, c in cmds) or "-"
                rows.append([label, name, f"{len(met)} / {cfg['epochs']}", sessions,
                             cfg["data"]["limit_train"] or "all", f"D={m.get('hidden_dim')}, K={m.get('num_modes')}",
                             cfg["seed"], f"{met[-1]['samples_per_s']:.0f}" if met else "-",
                             fmt_s(sum(t for t, _ in cmds)) if cmds else "-"])
        lines.append(table(["runs", "run", "epochs done / planned", "train commands (--epochs)", "training samples",
                            "model", "seed", "samples/s (last epoch)", "wall time of the train commands"], rows))
        first = next((read_config(r) for r in self._run_dirs() if read_config(r)), None)
        if first:
            o, lo, c = first["optim"], first["loss"], first["contrastive"]
            lines.append(f"\nEvery run: batch {first['batch_size']}, AdamW lr {o['lr']:g} ({o['warmup_steps']} warm-up "
                         f"steps, cosine to {o['min_lr_ratio']:.0%}), one torch thread, loss weights γ1 = "
                         f"{lo['gamma1']:g}, γ2 = {lo['gamma2']:g}, λ1 = {lo['lambda1']:g}, λ2 = {lo['lambda2']:g} and "
                         f"momenta {c['m_early']:g} / {c['m_mid']:g} / {c['m_late']:g} (the paper's), queue "
                         f"{c['queue_size']}, {c['n_clusters']} clusters; the resolved config is each run's "
                         "`config.toml`. The paper trains to convergence on an RTX 3090 (its schedule is in an "
                         "appendix we do not have); ours is a few epochs on a subset of each training part (evenly "
                         "spaced windows, `data.limit_train`), on a 2-core CPU shared with other jobs: far shorter "
                         "than the paper's. `amd train --resume` continues a run: re-run the script with a larger "
                         "`--epochs` (a resumed run re-spreads its cosine schedule over the new total).\n")
        steps = []
        for d in (self.eth_dir, self.nus_dir):
            for name, seconds, cmd in read_timings(d):
                steps.append([name, fmt_s(seconds), f"`{cmd}`"])
        if steps:
            lines.append("\nEvery command the scripts ran, with its wall time (`timings.tsv`):\n\n" +
                         table(["step", "wall time", "command"], steps))
        return "\n".join(lines)

    # --- headline and discussion
    def headline(self) -> dict:
        h = {}
        if self.eth:
            h["eth_avg"] = {m: mean_pair([self.eth_scene(m, s) for s in SCENES]) for m in ("amd", "cv", "kalman")}
            h["eth_top1"] = {m: mean_pair([self.eth_scene(m, s, "top_1pct") for s in SCENES])
                             for m in ("amd", "cv", "kalman")}
        if self.nus:
            h["nus"] = {m: {k: self.nus.get(m, "val", 6.0, "all", kk) for k, kk in (("5", 5), ("10", 10), ("1", 1))}
                        for m in ("amd", "cv", "kalman")}
        return h

    def summary(self) -> str:
        h = self.headline()
        rows = []
        pe = self.paper
        if "eth_avg" in h:
            rows.append(["ETH/UCY AVG minADE20/minFDE20", pair(h["eth_avg"]["amd"]), ppair(pe["table5"]["avg"]),
                         pair(h["eth_avg"]["cv"]), pair(h["eth_avg"]["kalman"])])
            rows.append(["ETH/UCY Top 1% (mean of scenes)", pair(h["eth_top1"]["amd"]),
                         ppair(pe["table1"]["eth-ucy"][0]), pair(h["eth_top1"]["cv"]), pair(h["eth_top1"]["kalman"])])
        else:
            rows.append(["ETH/UCY", NOT_RUN, ppair(pe["table5"]["avg"]), NOT_RUN, NOT_RUN])
        if "nus" in h:
            n = h["nus"]
            for label, k, metric, key in (("nuScenes minADE5 (6 s)", "5", "minADE", "minADE_5"),
                                          ("nuScenes minADE10 (6 s)", "10", "minADE", "minADE_10"),
                                          ("nuScenes minFDE1 (6 s)", "1", "minFDE", "minFDE_1"),
                                          ("nuScenes MR5 (6 s)", "5", "MR", "MR_5")):
                rows.append([label, val(n["amd"][k], metric), f"{pe['table4'][key]:.2f}", val(n["cv"][k], metric),
                             val(n["kalman"][k], metric)])
        else:
            rows.append(["nuScenes", NOT_RUN, "", NOT_RUN, NOT_RUN])
        return ("## Headline\n\n" + table(["", "AMD (ours)", "AMD (paper)", "CV (ours)", "Kalman (ours)"], rows))

    def matches(self) -> list[str]:
        """Cells of Tables 1, 4 and 5 where our AMD is at least as good as the paper's (both metrics of a pair)."""
        found = []
        for scene in SCENES:
            r, p = self.eth_scene("amd", scene), self.paper["table5"][scene]
            if r and r.get("n") and r["minADE"] <= p[0] and r["minFDE"] <= p[1]:
                found.append(f"Table 5 {scene}")
        for i, (label, col) in enumerate(ERROR_SUBSETS):
            r = mean_pair([self.eth_scene("amd", s, col) for s in SCENES])
            p = self.paper["table1"]["eth-ucy"][i]
            if r and r.get("n", 1) and r["minADE"] <= p[0] and r["minFDE"] <= p[1]:
                found.append(f"Table 1 ETH/UCY {label}")
            r = self.nus.get("amd", "val", 2.0, col) if self.nus else None
            p = self.paper["table1"]["nuscenes"][i]
            if r and r.get("n") and r["minADE"] <= p[0] and r["minFDE"] <= p[1]:
                found.append(f"Table 1 nuScenes {label}")
        if self.nus:
            for key, metric, k in (("minADE_5", "minADE", 5), ("minADE_10", "minADE", 10), ("minFDE_1", "minFDE", 1),
                                   ("MR_5", "MR", 5)):
                r = self.nus.get("amd", "val", 6.0, "all", k)
                if r and r.get("n") and r[metric] <= self.paper["table4"][key]:
                    found.append(f"Table 4 {key}")
        return found

    def curve_trend(self) -> tuple[int, int]:
        """(splits whose last epoch still lowered val minADE, splits with at least two epochs)."""
        still = total = 0
        for s in SCENES:
            c = read_metrics(self.eth_dir / "runs" / s) if self.eth_dir else []
            if len(c) >= 2:
                total += 1
                still += c[-1]["val_min_ade"] < c[-2]["val_min_ade"]
        return still, total

    def gap_sources(self) -> list[str]:
        """What the test figures after each schedule say about where the gap to the paper comes from."""
        out = []
        eth = sorted(_epoch_reports(self.eth_dir), key=lambda t: t[0])
        still, total = self.curve_trend()
        if len(eth) >= 2:
            p = self.paper["table5"]["avg"]

            def avg(rep):
                r = mean_pair([rep.get("amd", f"{s}/test", self.eth_h, "all") for s in SCENES])
                return r if r and r.get("n", 1) else None

            (nf, rf), (n0, r0), (n1, r1) = eth[0], eth[-2], eth[-1]
            af, a0, a1 = avg(rf), avg(r0), avg(r1)
            if af and a0 and a1:
                overall = (af["minFDE"] - a1["minFDE"]) / max(af["minFDE"] - p[1], 1e-9)
                last = (a0["minFDE"] - a1["minFDE"]) / max(a0["minFDE"] - p[1], 1e-9)
                text = (f"- **Where the gap comes from (ETH/UCY)**: {nf} → {n1} epochs moved the test average from "
                        f"{pair(af)} to {pair(a1)}, closing {overall:.0%} of the minFDE gap to the paper; the last "
                        f"extension ({n0} → {n1}) closed {last:.0%} of what was left. ")
                limit = read_config(self.eth_dir / "runs" / SCENES[0]).get("data", {}).get("limit_train", 0)
                if last < 0.05:
                    text += (f"More epochs on the same {limit or 'full'}-window training subsets now give little on "
                             f"the test scenes (even where the val error still falls: {still} of {total} splits); "
                             "the next levers are the full training sets (tens of thousands of windows per split) "
                             "and a larger model, with the longer schedule that goes with them.")
                else:
                    text += "The test figures are still moving: more epochs remain the first lever."
                out.append(text)
        nus = sorted(_epoch_reports(self.nus_dir), key=lambda t: t[0])
        if len(nus) >= 2:
            (n0, r0), (n1, r1) = nus[-2], nus[-1]
            g0, g1 = r0.get("amd", "val", 6.0, "all", 5), r1.get("amd", "val", 6.0, "all", 5)
            f0, f1 = r0.get("amd", "val", 6.0, "all", 1), r1.get("amd", "val", 6.0, "all", 1)
            if g0 and g1 and f0 and f1 and g0.get("n") and g1.get("n"):
                better = g1["minADE"] < g0["minADE"] and f1["minFDE"] < f0["minFDE"]
                limit = read_config(self.nus_dir / "runs" / "nuscenes").get("data", {}).get("limit_train", 0)
                verdict = ("still improved both" if better else
                           f"no longer improved both (the runs see the same {limit or 'all'} training samples "
                           "every epoch): on nuScenes the next levers are the rest of the training set, the model "
                           "size and the map, not only more epochs")
                out.append(f"- **Where the gap comes from (nuScenes)**: {n0} → {n1} epochs: minADE5 "
                           f"{g0['minADE']:.2f} → {g1['minADE']:.2f}, minFDE1 {f0['minFDE']:.2f} → "
                           f"{f1['minFDE']:.2f}; the longer schedule {verdict}.")
        return out

    def discussion(self) -> str:
        h = self.headline()
        out = ["## Discussion\n"]
        found = self.matches()
        out.append("- **Where we match or beat the paper**: " + (", ".join(found) if found else
                   "nowhere in Tables 1, 4 and 5 (both minADE and minFDE at least as good)") + ".")
        if "eth_avg" in h and h["eth_avg"]["amd"]:
            a, c, p = h["eth_avg"]["amd"], h["eth_avg"]["cv"], self.paper["table5"]["avg"]
            t, tc, tp = h["eth_top1"]["amd"], h["eth_top1"]["cv"], self.paper["table1"]["eth-ucy"][0]
            out.append(f"- **ETH/UCY, all samples**: our AMD averages {a['minADE']:.2f}/{a['minFDE']:.2f} m "
                       f"(best of 20), {a['minADE'] / c['minADE']:.2f}x / {a['minFDE'] / c['minFDE']:.2f}x the "
                       f"one-mode constant-velocity baseline of the same run ({c['minADE']:.2f}/{c['minFDE']:.2f}), "
                       f"and {a['minADE'] / p[0]:.1f}x / {a['minFDE'] / p[1]:.1f}x the paper's {p[0]:.2f}/{p[1]:.2f}.")
            better = [s for s in SCENES if self.eth_scene("amd", s) and self.eth_scene("cv", s)
                      and self.eth_scene("amd", s)["minFDE"] < self.eth_scene("cv", s)["minFDE"]]
            out.append(f"- AMD (best of 20) beats one-mode CV on minFDE in {len(better)} of 5 scenes "
                       f"({', '.join(better) or 'none'}).")
            if t and t.get("n", 1) and tc:
                out.append(f"- **Long tail (ETH/UCY Top 1%)**: {t['minADE']:.2f}/{t['minFDE']:.2f} against CV "
                           f"{tc['minADE']:.2f}/{tc['minFDE']:.2f} and the paper's {tp[0]:.2f}/{tp[1]:.2f} "
                           f"({t['minFDE'] / tp[1]:.1f}x the paper's minFDE, against {a['minFDE'] / p[1]:.1f}x on all "
                           "samples). The Top k% are the samples a constant-velocity Kalman filter gets most wrong: "
                           f"there AMD's minFDE is {tc['minFDE'] - t['minFDE']:.2f} m below CV's "
                           f"({t['minFDE'] / tc['minFDE']:.2f}x), on all samples {c['minFDE'] - a['minFDE']:.2f} m "
                           f"({a['minFDE'] / c['minFDE']:.2f}x).")
        else:
            out.append("- ETH/UCY: " + NOT_RUN + ".")
        if "nus" in h and h["nus"]["amd"]["5"]:
            n, p = h["nus"], self.paper["table4"]
            out.append(f"- **nuScenes**: minADE5 {n['amd']['5']['minADE']:.2f} (paper {p['minADE_5']:.2f}, CV "
                       f"{n['cv']['5']['minADE']:.2f}), minADE10 {n['amd']['10']['minADE']:.2f} (paper "
                       f"{p['minADE_10']:.2f}), minFDE1 {n['amd']['1']['minFDE']:.2f} (paper {p['minFDE_1']:.2f}, CV "
                       f"{n['cv']['1']['minFDE']:.2f}), MR5 {n['amd']['5']['MR']:.2f} (paper {p['MR_5']:.2f}, CV "
                       f"{n['cv']['5']['MR']:.2f}).")
            t1 = self.nus.get("amd", "val", 2.0, "top_1pct")
            c1 = self.nus.get("cv", "val", 2.0, "top_1pct")
            if t1 and t1.get("n") and c1:
                out.append(f"- nuScenes Top 1% at 2 s: {pair(t1)} (paper {ppair(self.paper['table1']['nuscenes'][0])}, "
                           f"CV {pair(c1)}).")
        else:
            out.append("- nuScenes: " + NOT_RUN + ".")
        bench = parse_benchmark(self.nus_dir / "benchmark_predict.txt" if self.nus_dir else None)
        if "AMD" in bench:
            out.append(f"- **Inference time**: {bench['AMD']['median_ms']:.2f} ms per scene at batch 1 on one CPU "
                       f"thread, {bench['AMD']['median_ms'] / bench['CV']['median_ms']:.0f}x the constant-velocity "
                       f"baseline of the same run, against the paper's {self.paper['table7']['AMD']} ms on an RTX "
                       "3090. Not a like-for-like comparison: our model is the small CPU configuration "
                       f"({bench.get('setup', '').split('K=10, ')[-1] or 'see Table 7'}), on synthetic scenes, and "
                       "the paper's model size and batch are not given.")
        if self.abl:
            split = self.abl_dir.name
            hz = self._horizon(self.abl, 4.8)
            res = {a: self.abl.get(self.abl.model_for_ablation(a), f"{split}/test", hz, "all")
                   for _, a in ABLATION_ORDER if self.abl.model_for_ablation(a)}
            top = {a: self.abl.get(self.abl.model_for_ablation(a), f"{split}/test", hz, "top_1pct") for a in res}
            if len(res) >= 2:
                lo, hi = min(r["minFDE"] for r in res.values()), max(r["minFDE"] for r in res.values())
                best_all = min(res, key=lambda a: res[a]["minFDE"])
                best_top = min(top, key=lambda a: top[a]["minFDE"])
                spread, seeded = [], set()
                for _seed, rep in self.seed_reports():
                    for a, ref_all in res.items():
                        other = rep.model_for_ablation(a)
                        for col, ref in (("all", ref_all), ("top_1pct", top[a])):
                            r = rep.get(other, f"{split}/test", hz, col) if other else None
                            if r and r.get("n") and ref:
                                spread.append((col, abs(r["minFDE"] - ref["minFDE"])))
                                seeded.add(a)
                if spread:
                    worst_all = max((d for c, d in spread if c == "all"), default=0.0)
                    worst_top = max((d for c, d in spread if c == "top_1pct"), default=0.0)
                    names = " and ".join(f"{ {a: l for l, a in ABLATION_ORDER}[a] } ({a})" for a in sorted(seeded))
                    noise = (f"Another seed (1) of {names} moved minFDE20 by up to {worst_all:.3f} m on all samples "
                             f"and {worst_top:.3f} m on the Top 1%: differences between variants below that are seed "
                             "noise.")
                    steps = [n for n, _, _ in read_timings(self.eth_dir)]
                    if any(steps.count(f"ablation {a}") > 1 for a in seeded):
                        noise += (" (The seed-0 runs were trained in several commands, each continuing the last with "
                                  "`--resume`; the other seed in one: the spread includes that difference too.)")
                else:
                    noise = ("Seed-to-seed variation was not measured: read differences of a few centimetres as "
                             "noise.")
                out.append(f"- **Ablations ({split})**: all-sample minFDE20 ranges {lo:.2f}-{hi:.2f} m over the "
                           f"{len(res)} variants; lowest on all samples: {best_all}, on the Top 1%: {best_top} "
                           f"(paper, on nuScenes: F, the full model, on both). {noise}")
        out += self.gap_sources()
        still, total = self.curve_trend()
        if not total:
            curve = "the learning curve is not yet measured"
        elif still:
            curve = (f"in {still} of {total} ETH/UCY splits the last epoch still lowered the validation error, so "
                     "those runs stopped before convergence")
        else:
            curve = f"in none of the {total} ETH/UCY splits did the last epoch still lower the validation error"
        cfg = next((read_config(self.eth_dir / "runs" / s) for s in SCENES
                    if self.eth_dir and read_config(self.eth_dir / "runs" / s)), {})
        m = cfg.get("model", {"hidden_dim": 64, "encoder_layers": 1, "scene_layers": 1})
        out.append(f"- **What limits it**: (1) the schedule: a few epochs on a subset of each training part on a "
                   f"shared 2-core CPU, against the paper's full training on a GPU; {curve}. (2) Model size: "
                   f"D = {m.get('hidden_dim')}, {m.get('encoder_layers')} Transformer and {m.get('scene_layers')} "
                   "scene-interaction layer(s) "
                   "(our defaults for the CPU budget; the paper's sizes are in its appendix, which we do not have). "
                   "(3) nuScenes data layout: the AgentFormer `nuscenes_pred` labels (2 Hz, 5 history steps) and "
                   "lane polylines traced from the 0.1 m raster maps instead of the devkit's vector map; and no "
                   "validation part, so the last epoch is evaluated. (4) The long-tail labels follow the paper's "
                   "three criteria with thresholds of our own (docs/long-tail.md): the subsets are comparable in "
                   "kind, not identical. (5) Table 6's paper column is nuScenes, ours ETH/UCY with a shorter "
                   "schedule than the main runs.")
        return "\n".join(out) + "\n"
