"""The evaluation report: report.md (the paper's tables), report.csv (every record), report.json (both),
and the same tables on the terminal."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from rich import box

from amdcli.atomic import write_json, write_text
from amdcli.console import console, summary_tables
from amdcli.evaluate.tables import PaperTable

CSV_COLUMNS = ("model", "part", "horizon_s", "k", "subset", "n", "minADE", "minFDE", "MR", "offroad")


def markdown_table(t: PaperTable) -> str:
    lines = [f"### {t.title}", "", "| " + " | ".join(t.columns) + " |", "|" + "---|" * len(t.columns)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in t.rows]
    if t.note:
        lines += ["", f"_{t.note}_"]
    return "\n".join(lines) + "\n"


def report_markdown(tables: list[PaperTable], inputs: list[dict], figures: list[str]) -> str:
    parts = ["# amd evaluate report", "", "| predictions | model | part | samples | K |", "|---|---|---|---|---|"]
    parts += [f"| {i['path']} | {i['model']} | {i['part']} | {i['samples']} | {i['num_modes']} |" for i in inputs]
    parts.append("")
    parts += [markdown_table(t) for t in tables]
    if figures:
        parts += ["## Figures", ""] + [f"[{Path(f).name}]({f}): the tables and the worst and tail cases in a browser"
                                       if f.endswith(".html") else f"![{Path(f).stem}]({f})" for f in figures] + [""]
    return "\n".join(parts)


def records_csv(records: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n", restval="")
    w.writeheader()
    for r in records:
        w.writerow({c: (f"{r[c]:.6f}" if isinstance(r[c], float) and c in ("minADE", "minFDE", "MR", "offroad")
                        else r[c])
                    for c in CSV_COLUMNS if c in r})
    return buf.getvalue()


def _json_safe(r: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()}


def write_report(out_dir: Path, tables: list[PaperTable], records: list[dict], inputs: list[dict], config: dict,
                 figures: list[str]) -> None:
    out_dir = Path(out_dir)
    write_text(report_markdown(tables, inputs, figures), out_dir / "report.md")
    write_text(records_csv(records), out_dir / "report.csv")
    write_json({"config": config, "inputs": inputs, "records": [_json_safe(r) for r in records],
                "tables": [{"key": t.key, "title": t.title, "columns": t.columns, "rows": t.rows, "note": t.note}
                           for t in tables], "figures": figures}, out_dir / "report.json")


def print_tables(tables: list[PaperTable]) -> None:
    """Every table on the terminal, split by columns where it is wider than the terminal (80 columns when
    redirected); the row labels repeat in each piece and no "minADE/minFDE" cell is cut."""
    for t in tables:
        for table in summary_tables(t.title, t.columns, t.rows, t.keep, console.width, box.SIMPLE_HEAD):
            console.print(table)
