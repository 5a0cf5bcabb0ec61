"""docs/results.md's Table 6 over several seeds (tools/results_tables.py): mean±std cells and each component's
effect against the spread between seeds, on report.json files written by hand."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
import make_results
from results_inputs import ablation_settings, mean_std, seed_effect

# minADE of the all subset by (ablation, seed); minFDE = 2 x minADE; Top 1 % = 10 x all
MIRROR = "--set contrastive.augment.random_mirror=true"   # the settings every variant trained with
ADE = {"full": (0.20, 0.21, 0.22), "noDCL": (0.30, 0.31, 0.32), "noTA": (0.19, 0.23, 0.21)}


def _report(path: Path, seed: int) -> None:
    records, inputs = [], []
    for ablation, ades in ADE.items():
        model = f"amd-{ablation}"
        inputs.append({"model": model, "part": "univ/test", "samples": 10, "num_modes": 20,
                       "meta": {"ablation": ablation, "seed": seed}})
        for subset, scale in (("all", 1.0), ("top_1pct", 10.0)):
            a = ades[seed] * scale
            records.append({"model": model, "part": "univ/test", "horizon_s": 4.8, "k": 20, "subset": subset,
                            "n": 10, "minADE": a, "minFDE": 2 * a})
        records.append({"model": model, "part": "univ/test", "horizon_s": 4.8, "k": 20, "subset": "top_2pct",
                        "n": 0, "minADE": None, "minFDE": None})
    path.mkdir(parents=True)
    (path / "report.json").write_text(json.dumps({"records": records, "inputs": inputs}))


@pytest.fixture()
def builder(tmp_path):
    root = tmp_path / "ablations"
    for seed in range(3):
        d = root / ("univ" if seed == 0 else f"univ-seed{seed}")
        _report(d / "report", seed)
        (d / "schedule.json").write_text(json.dumps({"split": "univ", "epochs": 12, "limit_train": 0,
                                                     "limit_val": 0, "seed": seed, "settings": MIRROR}))
    return _builder(root / "univ", tmp_path)


def _builder(ablations: Path, tmp_path: Path) -> make_results.Builder:
    """Table 6 from the ablation folder `ablations` (and its -seed<S> siblings) alone."""
    args = argparse.Namespace(paper=str(REPO / "tools" / "paper_tables.json"), zoo="",
                              eth_ucy=str(tmp_path / "absent"), nuscenes=str(tmp_path / "absent"),
                              ablations=str(ablations), ablation_split="univ", out=str(tmp_path / "r.md"))
    return make_results.Builder(args)


def test_mean_std_and_seed_effect_by_hand():
    rs = [{"n": 3, "minADE": a, "minFDE": 2 * a} for a in (1.0, 2.0, 3.0)]
    assert mean_std(rs) == "2.000±1.000/4.000±2.000"
    assert mean_std(rs[:1]) == "1.00/2.00"
    assert mean_std([{"n": 0}]) == "-"
    d, two_se = seed_effect([3.0, 4.0, 5.0], [1.0, 1.0, 1.0])
    assert d == pytest.approx(3.0) and two_se == pytest.approx(2 * math.sqrt(1 / 3))
    assert ablation_settings({"seed": 0}) == "" and ablation_settings({"settings": MIRROR}, " ") == f" {MIRROR}"


def test_table6_cells_are_mean_std_over_the_seeds(builder):
    text = builder.table6()
    assert f"12 epochs x all training samples, `amd train` settings `{MIRROR}`, seed(s) 0, 1, 2" in text
    row = next(line for line in text.splitlines() if line.startswith("| F full |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "2.100±0.100/4.200±0.200"        # Top 1 %: 10 x (0.20, 0.21, 0.22)
    assert cells[4] == "-"                              # an empty subset
    assert cells[-2] == "0.210±0.010/0.420±0.020"       # All
    assert "| B noTA |" in text and "| A base | × × × × | not yet run |" in text


def test_table6_effects_say_which_exceed_the_seed_spread(builder):
    text = builder.table6()
    dcl = next(line for line in text.splitlines() if line.startswith("| DCL |"))
    two_se = 2 * math.sqrt(0.01**2 / 3 + 0.01**2 / 3)
    assert f"+0.100 ± {two_se:.3f} **yes**" in dcl              # noDCL is 0.10 m worse on every seed
    ta = next(line for line in text.splitlines() if line.startswith("| TA |"))
    assert "+0.000 ± " in ta and " no |" in ta                  # noTA: same mean, wider spread
    base = next(line for line in text.splitlines() if line.startswith("| TA, MoCo, IC, DCL |"))
    assert base.count("not yet run") == 4


def test_zoo_page_lists_the_ablation_command_of_every_seed(builder):
    cmds = builder.ablation_commands()
    assert cmds[1:] == [f"tools/ablations.sh ../shared/data/eth_ucy ABLATIONS --split univ --epochs 12 "
                        f"--limit-train 0 --limit-val 0 --seed {seed} {MIRROR}" for seed in range(3)]


def test_reports_recorded_in_the_repository_are_named_by_their_relative_path(builder, tmp_path, monkeypatch):
    import results_zoo

    assert builder.ablations_arg() == "ABLATIONS/ablations/univ"            # outside the repository
    monkeypatch.setattr(results_zoo, "REPO", tmp_path)                      # as if the reports were in git
    assert builder.ablations_arg() == "ablations/univ"
    assert builder.ablation_commands()[1].endswith(f"--seed 0 {MIRROR} --record ablations")


def test_docs_table6_is_built_from_the_recorded_reports(tmp_path):
    """docs/results.md's Table 6 is what tools/make_results.py builds from docs/ablations (kept in git)."""
    b = _builder(REPO / "docs" / "ablations" / "univ", tmp_path)
    assert len(b.ablation_runs) >= 3                                        # the three seeds at least
    assert b.table6() in (REPO / "docs" / "results.md").read_text()
