"""tools/table6_nuscenes.py: Table 6 on nuScenes from recorded seeds, means and Welch effects by hand."""

import json

from example_scripts import load_example, regenerate_section


def _record(tmp_path, seed, values, epochs=12, settings="", tag=""):
    d = tmp_path / f"nuscenes-seed{seed}{tag}"
    (d / "report").mkdir(parents=True)
    inputs = [{"model": name, "meta": {"ablation": name}} for name in values]
    records = [{"model": name, "part": "val", "horizon_s": h, "k": 10, "subset": sub, "n": 9, "minADE": v,
                "minFDE": 2 * v, "MR": 0.5}
               for name, v in values.items() for h in (2.0, 6.0)
               for sub in ("top_1pct", "top_2pct", "top_3pct", "top_5pct", "all")]
    (d / "report" / "report.json").write_text(json.dumps({"inputs": inputs, "records": records}))
    (d / "schedule.json").write_text(json.dumps({"dataset": "nuscenes", "seed": seed, "epochs": epochs,
                                                 "settings": settings}))


def test_means_and_effects_by_hand(tmp_path):
    tool = load_example("table6_nuscenes")
    _record(tmp_path, 0, {"base": 1.0, "full": 0.5})
    _record(tmp_path, 1, {"base": 1.2, "full": 0.7})
    text = tool.table(tool.seed_records(tmp_path))
    assert "| A base | 2 | 1.100±0.141 / 2.200±0.283 |" in text
    assert "| F full | 2 | 0.600±0.141 / 1.200±0.283 |" in text
    # difference 0.5, two standard errors 2 * sqrt(0.02 / 2 + 0.02 / 2) = 0.283: larger, so "yes"
    assert "| A base | +0.500 ± 0.283 **yes** / +1.000 ± 0.566 **yes** |" in text



def test_effects_against_another_variant(tmp_path):
    tool = load_example("table6_nuscenes")
    _record(tmp_path, 0, {"base": 1.0, "noMoCo": 1.3, "full": 0.5})
    _record(tmp_path, 1, {"base": 1.2, "noMoCo": 1.3, "full": 0.7})
    text = tool.table(tool.seed_records(tmp_path), against="base")
    assert "Difference from the base model (variant minus base" in text
    # noMoCo minus base: 1.3 - 1.1 = 0.2; two standard errors 2 * sqrt(0 / 2 + 0.02 / 2) = 0.200, not larger
    assert "| C noMoCo | +0.200 ± 0.200 / +0.400 ± 0.400 |" in text
    assert "| F full | -0.500 ± 0.283 **yes** / -1.000 ± 0.566 **yes** |" in text
    assert "| A base | +" not in text

def _setting_record(tmp_path, seed, settings, value, epochs=12, tag="x"):
    d = tmp_path / f"nuscenes-seed{seed}-table8-{tag}"
    (d / "report").mkdir(parents=True)
    records = [{"model": "full", "part": "val", "horizon_s": h, "k": 10, "subset": sub, "n": 9, "minADE": value,
                "minFDE": 2 * value, "MR": 0.5} for h in (2.0, 6.0) for sub in ("top_1pct", "top_5pct", "all")]
    (d / "report" / "report.json").write_text(json.dumps({"inputs": [{"model": "full"}], "records": records}))
    (d / "schedule.json").write_text(json.dumps({"dataset": "nuscenes", "seed": seed, "settings": settings,
                                                 "epochs": epochs}))


def test_table8_groups_a_setting_over_its_seeds(tmp_path):
    tool = load_example("table8_nuscenes")
    _record(tmp_path, 0, {"full": 0.5})
    _record(tmp_path, 1, {"full": 0.7})
    _setting_record(tmp_path, 0, "--set loss.lambda2=0.5", 0.4)
    _setting_record(tmp_path, 1, "--set loss.lambda2=0.5", 0.6)
    text = tool.table(tmp_path)
    assert "| full (lambda1 = 1, lambda2 = 0.1), Table 6 | 0, 1 | 0.600±0.141 / 1.200±0.283 |" in text
    assert "| loss.lambda2=0.5 | 0, 1 | 0.500±0.141 / 1.000±0.283 |" in text


def test_table8_at_another_schedule_and_shared_lr(tmp_path):
    """--epochs 40 --settings optim.lr=2e-3: full and the cells of that schedule and lr, a cell named by what it
    sets beyond them; the 12-epoch records stay out, and out of the 12-epoch table the 40-epoch ones."""
    tool = load_example("table8_nuscenes")
    _record(tmp_path, 0, {"full": 0.5})
    _setting_record(tmp_path, 0, "--set loss.lambda2=0.5", 0.4)
    for seed, v in ((0, 0.3), (1, 0.5)):
        _record(tmp_path, seed, {"full": v}, epochs=40, settings="--set optim.lr=2e-3", tag="-full-lr2e-3")
    _setting_record(tmp_path, 0, "--set loss.lambda2=0.5 --set optim.lr=2e-3", 0.2, epochs=40, tag="y")
    text = tool.table(tmp_path, 40, "optim.lr=2e-3")
    assert "| full (lambda1 = 1, lambda2 = 0.1), Table 6 | 0, 1 | 0.400±0.141 / 0.800±0.283 |" in text
    assert "| loss.lambda2=0.5 | 0 | 0.200 / 0.400 |" in text and len(text.strip().split("\n")) == 4
    twelve = tool.table(tmp_path)
    assert "| loss.lambda2=0.5 | 0 | 0.400 / 0.800 |" in twelve and "0.200" not in twelve


def test_table8_departures_by_hand(tmp_path):
    """full at 0.5 and 0.7 (sd 0.1414): a one-seed cell takes full's sd, 2 SE = 2 sqrt(0.02 / 2 + 0.02 / 1) =
    0.346 on minADE (0.693 on minFDE, twice the values): 1.0 lies beyond on every figure (+0.400, +0.800), 0.8
    within (+0.200); a two-seed cell at 0.35 and 0.35 uses its own sd (0): 2 sqrt(0.01 + 0) = 0.200, so -0.250 lies
    beyond (with full's sd it would be 0.400, within)."""
    tool = load_example("table8_nuscenes")
    _record(tmp_path, 0, {"full": 0.5})
    _record(tmp_path, 1, {"full": 0.7})
    _setting_record(tmp_path, 0, "--set loss.lambda2=0.5", 1.0, tag="a")
    _setting_record(tmp_path, 0, "--set loss.lambda1=0.5", 0.8, tag="b")
    for seed in (0, 1):
        _setting_record(tmp_path, seed, "--set contrastive.m_early=0.9", 0.35, tag="c")
    lines = {line.split(":")[0]: line for line in tool.departures(tmp_path)}
    worse = lines["- loss.lambda2=0.5"]
    assert "Top 1 % @ 2 s minADE +0.400 ± 0.346 (worse)" in worse and "All @ 6 s minFDE +0.800 ± 0.693 (worse)" in worse
    assert worse.count("worse") == 8
    assert lines["- loss.lambda1=0.5"].endswith("within two standard errors on every figure")
    assert "Top 5 % @ 2 s minADE -0.250 ± 0.200 (better)" in lines["- contrastive.m_early=0.9"]
    assert tool.departures(tmp_path / "none") == []


def test_make_results_splices_a_section_in_place_or_before_fig4():
    tool = load_example("make_results")
    text = "# R\n\n## Table 6 on nuScenes: a\n\nold\n\n## Fig. 4 on nuScenes: b\n\nfig\n"
    assert tool.splice(text, "## Table 6 on nuScenes: a\n\nnew\n") == text.replace("old", "new")
    retitled = tool.splice(text, "## Table 6 on nuScenes: a, b\n\nnew\n")     # matched up to the colon
    assert retitled == text.replace("a\n\nold", "a, b\n\nnew")
    added = tool.splice(text, "## Table 8 on nuScenes: c\n\neight\n")
    assert added == ("# R\n\n## Table 6 on nuScenes: a\n\nold\n\n## Table 8 on nuScenes: c\n\neight\n\n"
                     "## Fig. 4 on nuScenes: b\n\nfig\n")


def test_make_results_puts_a_new_section_before_the_named_heading():
    tool = load_example("make_results")
    text = "# R\n\n## Shipped models\n\ns\n\n## Table 5: x\n\nt\n"
    added = tool.splice(text, "## Seeds: y\n\nseeds\n", "## Table 5:")
    assert added == "# R\n\n## Shipped models\n\ns\n\n## Seeds: y\n\nseeds\n\n## Table 5: x\n\nt\n"


def test_make_results_builds_the_40_epoch_section_from_its_records(tmp_path):
    """docs/ablations/e40 records (tools/ablations_nuscenes.sh --epochs 40 --record docs/ablations/e40) give the
    40-epoch Table 6 section, with each run's hold-out curve, placed before Table 8."""
    curves = load_example("holdout_curves")
    e40 = tmp_path / "e40"
    for seed, values in ((0, {"base": 1.0, "full": 0.5}), (1, {"base": 1.2, "full": 0.7})):
        _record(e40, seed, values, epochs=40)
        for name, v in values.items():
            metrics = tmp_path / f"{name}{seed}.csv"
            metrics.write_text("epoch,val_min_ade,val_min_fde\n" + "".join(f"{e},{v + 1 / e},{2 * v}\n"
                                                                            for e in range(1, 41)))
            curves.record_curve(metrics, e40 / f"nuscenes-seed{seed}" / "curves" / f"{name}.csv")
    text = regenerate_section(tmp_path, "table6_nuscenes_e40", "## Table 6 on nuScenes: a", "## Table 8 on nuScenes: b")
    assert text.index("## Table 6 on nuScenes: a") < text.index("## Table 6 on nuScenes at 40 epochs:") \
        < text.index("## Table 8 on nuScenes: b")
    assert "| A base | 2 | 1.100±0.141 / 2.200±0.283 |" in text
    # base's curve at epoch 40: mean of 1.0 + 1/40 and 1.2 + 1/40; its best is epoch 40 for both seeds
    assert "| base | 0, 1 | 1.183 | 1.150 | 1.133 | 1.125 | 1.125 (40, 40) |" in text


def test_no_difference_block_before_two_seeds(tmp_path):
    tool = load_example("table6_nuscenes")
    _record(tmp_path, 0, {"base": 1.0, "full": 0.5})
    text = tool.table(tool.seed_records(tmp_path))
    assert "| A base | 1 | 1.000 / 2.000 |" in text and "Difference from the full model" not in text


def test_a_record_at_another_schedule_is_left_out_where_one_is_named(tmp_path):
    tool = load_example("table6_nuscenes")
    _record(tmp_path, 0, {"full": 0.5})
    _record(tmp_path / "x", 1, {"full": 0.9}, epochs=40)
    (tmp_path / "x" / "nuscenes-seed1").rename(tmp_path / "nuscenes-seed1-e40")
    assert sorted(tool.seed_records(tmp_path)) == [0, 1]
    assert sorted(tool.seed_records(tmp_path, 12)) == [0] and sorted(tool.seed_records(tmp_path, 40)) == [1]


def test_one_seed_alone(tmp_path, capsys):
    tool = load_example("table6_nuscenes")
    _record(tmp_path, 0, {"full": 0.5})
    _record(tmp_path / "x", 1, {"full": 0.9})
    (tmp_path / "x" / "nuscenes-seed1").rename(tmp_path / "nuscenes-seed1-full")
    tool.main([str(tmp_path), "--seed", "1"])
    out = capsys.readouterr().out
    assert "| F full | 1 | 0.900 / 1.800 |" in out and "0.500" not in out


def test_make_results_adds_table8_at_40_epochs_once_a_cell_is_recorded(tmp_path):
    """docs/ablations/e40-lr gives Table 8's 40-epoch section after the 12-epoch one, and only with a cell."""
    lr = tmp_path / "e40-lr"
    _record(lr, 0, {"full": 0.3}, epochs=40, settings="--set optim.lr=2e-3", tag="-full-lr2e-3")
    before, after = "## Table 8 on nuScenes: a", "## Fig. 4 on nuScenes: b"
    assert "40 epochs and 2e-3" not in regenerate_section(tmp_path, "table8_nuscenes_e40_lr", before, after)
    _setting_record(lr, 0, "--set optim.lr=2e-3 --set loss.lambda1=0.5", 0.2, epochs=40, tag="y")
    text = regenerate_section(tmp_path, "table8_nuscenes_e40_lr", before, after)
    assert text.index(before) < text.index("## Table 8 on nuScenes at 40 epochs and 2e-3:") < text.index(after)
    assert "| full (lambda1 = 1, lambda2 = 0.1), Table 6 | 0 | 0.300 / 0.600 |" in text
    assert "| loss.lambda1=0.5 | 0 | 0.200 / 0.400 |" in text


def test_figure_points_are_percent_above_full_by_hand(tmp_path):
    """base 1.0 and 1.2 against full 0.5 and 0.7 (mean 0.6): +66.7 % and +100 %, mean +83.3 %, two standard
    errors of that mean 2 * 23.57 / sqrt(2) = 33.3 %; the paper's A on its Top 1 % minADE: 1.55 / 1.08 - 1."""
    tool = load_example("table6_figure")
    _record(tmp_path, 0, {"base": 1.0, "full": 0.5})
    _record(tmp_path, 1, {"base": 1.2, "full": 0.7})
    top1_ade = tool.points(load_example("table6_nuscenes").seed_records(tmp_path))[0]
    assert [round(x, 1) for x in top1_ade["base"]["seeds"]] == [66.7, 100.0]
    assert round(top1_ade["base"]["mean"], 1) == 83.3 and round(top1_ade["base"]["two_se"], 1) == 33.3
    assert round(top1_ade["full"]["mean"], 6) == 0.0
    assert round(tool.paper_points(0, "minADE")["base"], 2) == round(100 * (1.55 / 1.08 - 1), 2)
    out = tmp_path / "fig" / "t6.png"
    tool.main([str(tmp_path), "--out", str(out)])
    assert out.read_bytes()[:4] == b"\x89PNG" and [p.name for p in out.parent.iterdir()] == ["t6.png"]


def test_fig4_section_shows_each_recorded_schedule():
    """docs/results.md's Fig. 4 section: one subsection per figure recorded in docs/figures, with its command."""
    from pathlib import Path

    tool = load_example("results_nuscenes_ablations")
    text = tool.NuscenesAblationSections().fig4_nuscenes()
    figures = Path(__file__).resolve().parents[1] / "docs" / "figures"
    for tag, when in (("", "Table 6's 12 epochs"), ("-e40", "40 epochs")):
        if (figures / f"fig4-nuscenes{tag}.json").is_file():
            assert f"### At {when}" in text and f"--out docs/figures/fig4-nuscenes{tag}.png`" in text
    assert text.count("| full |") == text.count("### At ") >= 1
