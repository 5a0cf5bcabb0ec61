"""Build docs/results.md from what tools/reproduce.sh and tools/ablations.sh wrote, or (--zoo) from the
scores of the shipped models that tools/results_from_zoo.sh wrote.

Every measured figure comes from a file those scripts wrote: the report.json of `amd evaluate`, the metrics.csv
and config.toml of `amd train`, timings.tsv (each command and its wall time) and the output of
benchmarks/predict.py. The paper's figures come from tools/paper_tables.json (transcribed from the paper)
and always sit in their own, labelled column. A part that has not been run yet is marked "not yet run".

    .venv/bin/python tools/make_results.py --eth-ucy /tmp/amd-results/eth-ucy \
        --nuscenes /tmp/amd-results/nuscenes --out docs/results.md
    tools/results_from_zoo.sh ../shared/data/eth_ucy ../shared/data/nuscenes_pred_agentformer /tmp/zoo-results
    .venv/bin/python tools/make_results.py --zoo /tmp/zoo-results --out docs/results.md --readme README.md
    .venv/bin/python tools/make_results.py --ablations docs/ablations/univ --sections table6_nuscenes,table8_nuscenes
    .venv/bin/python tools/make_results.py --ablations docs/ablations/univ --sections table6_nuscenes_e40,seeds

--sections regenerates only the named sections that come from records in the repository (RECORD_SECTIONS) and
puts them in place in --out, leaving the rest of the file as it is.

Paths in the output are relative: the repository is ".", raw data under its parent "../...", and the results
folders RESULTS/... (they live outside the repository).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from results_inputs import NOT_RUN, Report, pair, ppair, read_json, table, val
from results_tables import PaperTables
from results_text import Narrative
from results_nuscenes_ablations import NuscenesAblationSections
from results_zoo import ZooSections

HERE = Path(__file__).resolve().parent


class Builder(PaperTables, Narrative, ZooSections, NuscenesAblationSections):
    """docs/results.md from the run folders: the tables (PaperTables) and the text (Narrative); with --zoo
    from the shipped models' predictions (ZooSections: head and model list); the nuScenes ablation sections from
    the records in git (NuscenesAblationSections)."""

    def __init__(self, args):
        self.paper = json.loads(Path(args.paper).read_text())
        self.zoo_out = Path(args.zoo) if args.zoo else None
        if self.zoo_out:
            args.eth_ucy, args.nuscenes = str(self.zoo_out / "eth-ucy"), str(self.zoo_out / "nuscenes")
            args.ablations = args.ablations or None
        self.eth_dir = Path(args.eth_ucy) if args.eth_ucy else None
        self.nus_dir = Path(args.nuscenes) if args.nuscenes else None
        self.abl_dir = Path(args.ablations) if args.ablations else (
            self.eth_dir / "ablations" / args.ablation_split if self.eth_dir and args.ablations is not None else None)
        self.eth = Report.load(self.eth_dir / "report" / "report.json") if self.eth_dir else None
        self.nus = Report.load(self.nus_dir / "report" / "report.json") if self.nus_dir else None
        self.abl = Report.load(self.abl_dir / "report" / "report.json") if self.abl_dir else None
        self.eth_h = self._horizon(self.eth, 4.8)
        self.out = Path(args.out)

    @staticmethod
    def _horizon(rep: Report | None, default: float) -> float:
        if rep is None:
            return default
        return max(k[2] for k in rep.records)

    def eth_scene(self, model: str, scene: str, subset: str = "all") -> dict | None:
        return self.eth.get(model, f"{scene}/test", self.eth_h, subset) if self.eth else None

    def _seed_dirs(self) -> list[Path]:
        if not self.abl_dir:
            return []
        return sorted(d for d in self.abl_dir.parent.glob(f"{self.abl_dir.name}-seed*") if d.is_dir())

    def build(self) -> str:
        return relative_paths(self.build_zoo() if self.zoo_out else self.build_runs(), self._result_dirs())

    def build_zoo(self) -> str:
        sections = [self.zoo_head(), self.summary(), self.protocol(), self.shipped_models(), self.seeds(),
                    self.table5(), self.table1(), self.table2(), self.table3(), self.table4(), self.rankings()]
        if self.abl_dir:
            sections += [self.reproduces_nuscenes(), self.table6(), self.table6_nuscenes(), self.table6_nuscenes_lr(),
                         self.table6_nuscenes_e40(), self.table6_nuscenes_e40_lr(), self.table8_nuscenes(),
                         self.table8_nuscenes_e40_lr(), self.screens_nuscenes_e40(), self.fig4_nuscenes()]
        return "\n".join(sections)

    def _result_dirs(self) -> list[Path]:
        return [d for d in (self.zoo_out, self.eth_dir, self.nus_dir) if d]

    def build_runs(self) -> str:
        cmds = []
        for d, data_set in ((self.eth_dir, "eth-ucy"), (self.nus_dir, "nuscenes")):
            script = f"tools/reproduce.sh {data_set}"
            sched = read_json(d / "schedule.json") if d else {}
            if sched:
                tail = (f"--limit-train {sched['limit_train']} --seed {sched['seed']}"
                        + (" --smoke" if sched.get("smoke") else ""))
                cmds += _schedule_cmds(f"{script} {sched['raw']} {d}", tail, _epochs_run(d, sched["epochs"]))
        raw = (read_json(self.eth_dir / "schedule.json") if self.eth_dir else {}).get("raw", "<ETH/UCY raw>")
        for d in ([self.abl_dir] if self.abl_dir else []) + [d for d in self._seed_dirs()]:
            sched = read_json(d / "schedule.json")
            if sched:
                tail = (f"--limit-train {sched['limit_train']} --seed {sched['seed']}"
                        + (f' --variants "{sched["variants"]}"' if sched.get("variants") != ALL_VARIANTS else "")
                        + (" --smoke" if sched.get("smoke") else ""))
                cmds += _schedule_cmds(f"tools/ablations.sh {raw} {self.abl_dir.parent.parent} --split "
                                       f"{sched['split']}", tail, _epochs_run(d, sched["epochs"]))
        dirs = (self.eth_dir, self.nus_dir, self.abl_dir, *self._seed_dirs())
        schedules = [read_json(d / "schedule.json") for d in dirs if d and (d / "schedule.json").is_file()]
        code = sorted({str(x.get("commit", "unknown")).split(" ")[0] for x in schedules})
        scripts = sorted({str(x.get("commit", "unknown")).rsplit(" ", 1)[-1].rstrip(")") for x in schedules})
        commits = f"amdcli at {', '.join(code) or NOT_RUN}; the scripts of tools/ at {', '.join(scripts) or NOT_RUN}"
        out = self.out.resolve()
        shown = out.relative_to(HERE.parent) if out.is_relative_to(HERE.parent) else out
        cmds.append(f".venv/bin/python tools/make_results.py --eth-ucy {self.eth_dir} --nuscenes {self.nus_dir} "
                    f"--out {shown} --readme README.md")
        head = ("# Results on real data\n\n"
                "Generated by `tools/make_results.py`; do not edit by hand. Every figure in a column marked "
                "*(ours)* comes from the commands below (their report.json, metrics.csv, timings.tsv and "
                "benchmark output); the columns marked *(paper)* are the paper's own figures, transcribed in "
                "`tools/paper_tables.json`. Cells marked *not yet run* are parts of the schedule that had not "
                "finished when this file was generated. The results folders live outside the repository (RESULTS below; ../ is the repository's parent folder).\n\n"
                f"Machine: {platform.machine()} CPU, 2 cores shared with other jobs, Python "
                f"{platform.python_version()}; no GPU. Code: {commits} (every run used an exported snapshot, "
                "`git archive`, so changes in the shared working tree could not mix into a series). Each later "
                "command with a larger `--epochs` continues the runs of the one before (`amd train --resume`).\n\n"
                "```bash\n"
                + "\n".join(cmds) + "\n```\n")
        sections = [head, self.summary(), self.table5(), self.table1(), self.table2(), self.table3(),
                    self.table4(), self.table6(), self.table7(), self.learning_curve(), self.schedule(),
                    self.discussion()]
        return "\n".join(sections)


ALL_VARIANTS = "base noTA noMoCo noIC noDCL full"


def _epochs_run(out: Path, planned: int) -> list[int]:
    """The schedules run into OUT: the N of every OUT/report-epochs<N> (kept by the scripts), plus the planned one."""
    done = {int(d.name[len("report-epochs"):]) for d in out.glob("report-epochs*") if d.name[13:].isdigit()}
    return sorted(done | {int(planned)})


def _schedule_cmds(head: str, tail: str, epochs: list[int]) -> list[str]:
    return [f"{head} --epochs {n} {tail}" for n in epochs]


REPO = HERE.parent


def relative_paths(text: str, result_dirs: list[Path]) -> str:
    """Absolute paths of this machine -> relative ones: the repository's own -> ".", its parent -> "..",
    the results folders (outside the repository) -> RESULTS/<name>; `.venv/bin/amd` -> `amd`."""
    swaps = [(f"{REPO}/.venv/bin/amd ", "amd "), (f"{REPO}/", ""), (str(REPO), ".")]
    for d in result_dirs:
        d = d.resolve()
        if d.is_relative_to(REPO):
            continue
        root = d if d.name not in ("eth-ucy", "nuscenes") else d.parent
        swaps.insert(0, (str(root), "RESULTS"))
    swaps.append((f"{REPO.parent}/", "../"))
    for old, new in sorted(swaps, key=lambda s: -len(s[0])):
        text = text.replace(old, new)
    return text


README_START, README_END = "<!-- results:start (tools/make_results.py) -->", "<!-- results:end -->"


def readme_block(b: Builder) -> str:
    """The README's short results section: the headline figures and the link to docs/results.md."""
    h = b.headline()
    if b.zoo_out:
        intro = ("Scored by `amd evaluate` from the models shipped with amdcli (`amd models` lists them; "
                 "`amd predict INPUT --checkpoint NAME` uses one); all tables, the models' schedules and the "
                 "commands that retrain them are in [docs/results.md](docs/results.md). Regenerate with "
                 "`tools/results_from_zoo.sh RAW_ETH_UCY RAW_NUSCENES OUT` and "
                 "`python tools/make_results.py --zoo OUT --readme README.md`. Which data chose what: each "
                 "recipe on validation parts or scenes held out of training by a rule written first, test read "
                 "once per model (ETH/UCY: the five test scenes; nuScenes: val); each ETH/UCY model is its recipe's "
                 "seed 0, the nuScenes model an ensemble of three runs ([docs/results.md]"
                 "(docs/results.md#how-these-figures-were-chosen)); the spread over seeds is in [docs/results.md]"
                 "(docs/results.md#seeds-the-spread-of-each-shipped-recipe-test).")
    else:
        intro = ("Measured on a shared 2-core CPU with a short schedule (far shorter than the paper's GPU "
             "training); all tables, the schedule, the learning curve and what limits the figures are in "
             "[docs/results.md](docs/results.md). Reproduce with `tools/reproduce.sh eth-ucy|nuscenes RAW OUT` "
             "and `tools/ablations.sh RAW OUT`, then "
             "`python tools/make_results.py --eth-ucy OUT --nuscenes OUT --readme README.md`.")
    lines = [README_START, "## Results on real data", "", intro, ""]
    rows = []
    if h.get("eth_avg", {}).get("amd"):
        rows.append(["ETH/UCY average minADE20/minFDE20 (m)", pair(h["eth_avg"]["amd"]),
                     ppair(b.paper["table5"]["avg"]),
                     pair(h["eth_avg"]["cv"])])
    if h.get("nus", {}).get("amd", {}).get("5"):
        n = h["nus"]
        p4 = b.paper["table4"]
        ours = f"{val(n['amd']['5'], 'minADE')} / {val(n['amd']['1'], 'minFDE')} / {val(n['amd']['5'], 'MR')}"
        paper = f"{p4['minADE_5']:.2f} / {p4['minFDE_1']:.2f} / {p4['MR_5']:.2f}"
        cv = f"{val(n['cv']['5'], 'minADE')} / {val(n['cv']['1'], 'minFDE')} / {val(n['cv']['5'], 'MR')}"
        rows.append(["nuScenes minADE5 / minFDE1 / MR5 at 6 s", ours, paper, cv])
    if rows:
        lines.append(table(["", "AMD (ours)", "AMD (paper)", "constant velocity (ours)"], rows))
        from seed_spread import load, mean_sentence, vehicle_sentence

        spread = load() if b.zoo_out else ({}, {})
        seeds = " ".join(s for s in (mean_sentence(*spread), vehicle_sentence(*spread)) if s)
        if seeds:
            lines += [seeds, ""]
    else:
        lines.append(f"Headline figures: {NOT_RUN}.\n")
    lines.append(README_END)
    return "\n".join(lines)


def update_readme(path: Path, block: str) -> None:
    """Replace the marked block of README.md (or append it once)."""
    text = path.read_text()
    if README_START in text and README_END in text:
        head, rest = text.split(README_START, 1)
        tail = rest.split(README_END, 1)[1]
        text = head + block + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(text)


RECORD_SECTIONS = ("table6_nuscenes", "table6_nuscenes_lr", "table6_nuscenes_e40", "table6_nuscenes_e40_lr",
                   "table8_nuscenes", "table8_nuscenes_e40_lr", "screens_nuscenes_e40", "fig4_nuscenes",
                   "seeds", "reproduces_nuscenes")
# where a record section that docs/results.md does not hold yet goes: before this heading (default Fig. 4's)
FIG4 = "## Fig. 4 on nuScenes"
NEW_SECTION_BEFORE = {"seeds": "## Table 5:", "reproduces_nuscenes": "## Table 6: ablations",
                      "table6_nuscenes_e40": "## Table 8 on nuScenes",
                      "table6_nuscenes_e40_lr": "## Table 8 on nuScenes",
                      "table6_nuscenes_lr": "## Table 6 on nuScenes at 40 epochs"}


def splice(text: str, section: str, before: str = FIG4) -> str:
    """`text` with the section under `section`'s heading (matched up to its colon, so a retitled section is
    replaced too) replaced by `section`; a new one goes before the heading `before`, else at the end."""
    heading, body = section.split("\n", 1)[0], section.strip("\n") + "\n"
    found = re.search("^" + re.escape(heading.split(":")[0] + ":"), text, re.M)
    if found:
        start = found.start()
        end = text.find("\n## ", start)
        return text[:start] + body + ("" if end < 0 else text[end:])
    anchor = text.find("\n" + before)
    if anchor < 0:
        return text.rstrip("\n") + "\n\n" + body
    return text[:anchor + 1] + body + text[anchor:]


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--eth-ucy", default="/tmp/amd-results/eth-ucy", help="OUT of tools/reproduce.sh eth-ucy")
    ap.add_argument("--nuscenes", default="/tmp/amd-results/nuscenes", help="OUT of tools/reproduce.sh nuscenes")
    ap.add_argument("--zoo", default="", help="OUT of tools/results_from_zoo.sh: results of the shipped "
                                              "models (sets --eth-ucy OUT/eth-ucy, --nuscenes OUT/nuscenes)")
    ap.add_argument("--ablations", default="", help="OUT/ablations/<split> of tools/ablations.sh "
                                                    "(default: under --eth-ucy)")
    ap.add_argument("--ablation-split", default="zara1")
    ap.add_argument("--paper", default=str(HERE / "paper_tables.json"))
    ap.add_argument("--out", default=str(HERE.parent / "docs" / "results.md"))
    ap.add_argument("--readme", default="", help="also update the results block of this README.md")
    ap.add_argument("--sections", default="", help="only these comma-separated RECORD_SECTIONS, put in place in --out")
    args = ap.parse_args(argv)
    if args.sections:
        return write_sections(args)
    builder = Builder(args)
    text = builder.build()
    if args.readme:
        update_readme(Path(args.readme), readme_block(builder))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"results: {out}")
    return out


def write_sections(args) -> Path:
    """Regenerate the RECORD_SECTIONS named in --sections from the records, in place in --out."""
    names = [n.strip() for n in args.sections.split(",") if n.strip()]
    unknown = [n for n in names if n not in RECORD_SECTIONS]
    if unknown or not args.ablations:
        raise SystemExit(f"--sections takes {', '.join(RECORD_SECTIONS)} with --ablations (got {args.sections!r})")
    args.eth_ucy = args.nuscenes = args.zoo = ""
    builder = Builder(args)
    out = Path(args.out)
    text = out.read_text()
    for name in names:
        section = getattr(builder, name)()
        if section:
            text = splice(text, section, NEW_SECTION_BEFORE.get(name, FIG4))
    out.write_text(text)
    print(f"results: {out} ({', '.join(names)})")
    return out


if __name__ == "__main__":
    main()
