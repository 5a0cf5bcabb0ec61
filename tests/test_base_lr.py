"""tools/base_lr.py: the lr chosen on the hold-out, then the Table 6 rule against full, by hand."""

import json

import pytest

from example_scripts import load_example, regenerate_section

SUBSETS = ("top_1pct", "top_2pct", "top_3pct", "top_5pct", "all")


def _record(d, seed, values, settings="", holdout6=None, epochs=12, variant="base"):
    """A record of `values` ({ablation: val minADE}, minFDE twice it), with `variant`'s hold-out at 6 s if given."""
    (d / "report").mkdir(parents=True)
    inputs = [{"model": name, "meta": {"ablation": name}} for name in values]
    records = [{"model": name, "part": "val", "horizon_s": h, "k": 10, "subset": sub, "n": 9, "minADE": v,
                "minFDE": 2 * v, "MR": 0.5} for name, v in values.items() for h in (2.0, 6.0) for sub in SUBSETS]
    (d / "report" / "report.json").write_text(json.dumps({"inputs": inputs, "records": records}))
    (d / "schedule.json").write_text(json.dumps({"dataset": "nuscenes", "seed": seed, "epochs": epochs,
                                                 "settings": settings}))
    if holdout6 is not None:
        lines = [json.dumps({"checkpoint": f"OUT/seed{seed}/{variant}/best.pt", "horizon_s": h, "k": 10,
                             "top1": [1.0, 2.0, 29], "top5": [0.8, 1.6, 146], "all": [a, 2 * a, 2937]})
                 for h, a in ((2.0, 0.4), (6.0, holdout6))]
        (d / "holdout.jsonl").write_text("\n".join(lines) + "\n")


def test_lr_chosen_on_the_holdout_then_the_rule(tmp_path):
    tool = load_example("base_lr")
    t6, lr = tmp_path / "t6", tmp_path / "lr"
    _record(t6 / "nuscenes-seed0", 0, {"base": 1.5, "full": 1.30})
    _record(t6 / "nuscenes-seed1", 1, {"base": 1.6, "full": 1.34})
    _record(lr / "nuscenes-seed0-lr1e-3", 0, {"base": 1.4}, "--set optim.lr=1e-3", holdout6=1.30)
    _record(lr / "nuscenes-seed0-lr2e-3", 0, {"base": 1.35}, "--set optim.lr=2e-3", holdout6=1.20)
    text = tool.report(lr, t6)
    assert "Chosen on the hold-out: optim.lr=2e-3" in text          # 1.20 < 1.30 at 6 s
    assert "| base, optim.lr=1e-3 | 1 | 1.400 / 2.800 |" in text
    assert "| full, Table 6 (lr 4e-3) | 2 | 1.320 / 2.640 |" in text
    assert "has 1 val seed(s) and full, Table 6 (lr 4e-3) 2" in text
    # a second seed of the chosen lr: base 1.35, 1.45 (mean 1.40) against full 1.30, 1.34 (mean 1.32)
    _record(lr / "nuscenes-seed1-lr2e-3", 1, {"base": 1.45}, "--set optim.lr=2e-3")
    base = tool.val_records(lr)["optim.lr=2e-3"]
    full = [s["full"] for s in tool.seed_records(t6, 12).values()]
    wins, why = tool.verdict(base, full)
    # minADE: difference 0.08, two standard errors 2 * sqrt(0.005 / 2 + 0.0008 / 2) = 0.108: not beyond
    assert not wins and why[0].startswith("Top 1 % minADE at 2 s: +0.080 not beyond two standard errors (0.108)")
    text = tool.report(lr, t6)
    assert "full does not beat it" in text and "| +0.080 ± 0.108 / +0.160 ± 0.215 |" in text
    # full at the base's lr, recorded beside it, and named with --full
    _record(lr / "nuscenes-seed0-full-lr2e-3", 0, {"full": 1.0}, "--set optim.lr=2e-3")
    _record(lr / "nuscenes-seed1-full-lr2e-3", 1, {"full": 1.1}, "--set optim.lr=2e-3")
    text = tool.report(lr, t6, "optim.lr=2e-3")
    assert "| full, optim.lr=2e-3 | 2 | 1.050 / 2.100 |" in text
    assert "full, optim.lr=2e-3 (2 seeds) against the base at optim.lr=2e-3 (2 seeds): full beats it" in text


def test_the_rule_passes_and_fails_on_all(tmp_path):
    tool = load_example("base_lr")

    def cells(top1, all_):
        value = {"top_1pct": top1, "all": all_}
        return {(h, s): {"minADE": value[s], "minFDE": 2 * value[s]} for h in (2.0, 6.0) for s in value}

    base = [cells(1.50, 1.00), cells(1.52, 1.01)]
    assert tool.verdict(base, [cells(1.30, 1.00), cells(1.31, 1.01)]) == (True, [])
    wins, why = tool.verdict(base, [cells(1.30, 1.20), cells(1.31, 1.21)])     # full much worse on All
    assert not wins and all(w.startswith("All") for w in why) and len(why) == 4
    wins, why = tool.verdict(base, [cells(1.47, 1.00), cells(1.48, 1.01)])     # beyond 2 SE but under 5 %
    assert not wins and "less than 5 %" in why[0]


def test_make_results_builds_the_own_lr_section_from_its_records(tmp_path):
    """docs/ablations/base-lr records give docs/results.md's own-lr section, placed before the 40-epoch one."""
    _record(tmp_path / "nuscenes-seed0", 0, {"base": 1.5, "full": 1.30})
    _record(tmp_path / "base-lr" / "nuscenes-seed0-lr2e-3", 0, {"base": 1.35}, "--set optim.lr=2e-3", holdout6=1.2)
    _record(tmp_path / "base-lr" / "nuscenes-seed0-full-lr2e-3", 0, {"full": 1.25}, "--set optim.lr=2e-3")
    text = regenerate_section(tmp_path, "table6_nuscenes_lr", "## Table 6 on nuScenes: a",
                              "## Table 6 on nuScenes at 40 epochs: b")
    assert text.index("## Table 6 on nuScenes: a") < text.index("## Table 6 on nuScenes at each model's own lr:") \
        < text.index("## Table 6 on nuScenes at 40 epochs: b")
    assert "| full, optim.lr=2e-3 | 1 | 1.250 / 2.500 |" in text and "Chosen on the hold-out: optim.lr=2e-3." in text


def _e40_records(tmp_path, full_own_holdout6):
    """40-epoch records: base and full at Table 6's lr (the full one's hold-out at 6 s given) and at 2e-3."""
    e40, lr = tmp_path / "e40", tmp_path / "e40-lr"
    _record(e40 / "nuscenes-seed0-base", 0, {"base": 1.7}, holdout6=1.44, epochs=40)
    _record(e40 / "nuscenes-seed0-full", 0, {"full": 1.25}, holdout6=full_own_holdout6, epochs=40, variant="full")
    _record(lr / "nuscenes-seed0-base-lr2e-3", 0, {"base": 1.3}, "--set optim.lr=2e-3", holdout6=1.10, epochs=40)
    _record(lr / "nuscenes-seed0-full-lr2e-3", 0, {"full": 1.2}, "--set optim.lr=2e-3", holdout6=1.15, epochs=40,
            variant="full")
    return e40, lr


def test_another_schedule_counts_table6s_own_base_as_a_candidate(tmp_path):
    """At 40 epochs the recorded 4e-3 base (no extra settings) competes with the lr runs on the hold-out; a 12-epoch
    record beside them is left out."""
    tool = load_example("base_lr")
    e40, lr = _e40_records(tmp_path, 1.10)
    _record(lr / "nuscenes-seed0-old", 0, {"base": 9.0}, "--set optim.lr=1e-3", holdout6=0.5)     # 12 epochs
    text = tool.report(lr, e40, epochs=40)
    assert "Chosen on the hold-out: optim.lr=2e-3." in text and "optim.lr=1e-3" not in text
    assert "| Table 6 (lr 4e-3) | 0 |" in text and "| base, Table 6 (lr 4e-3) | 1 | 1.700 / 3.400 |" in text
    assert "| full, Table 6 (lr 4e-3) | 1 | 1.250 / 2.500 |" in text
    assert "Chosen on the hold-out for the full model: Table 6 (lr 4e-3)." in text      # 1.10 < 1.15
    one = tool.report(lr, e40, epochs=40, seed=0)
    assert "| base, optim.lr=2e-3 | 1 | 1.300 / 2.600 |" in one and "| full, optim.lr=2e-3 | 1 | 1.200 / 2.400 |" in one
    assert "| full, optim.lr=2e-3 |" not in tool.report(lr, e40, epochs=40, seed=1)
    assert tool.at_schedule({"epochs=40 optim.lr=2e-3": 1, "optim.lr=1e-3": 2, "epochs=40": 3}, 40) == \
        {"optim.lr=2e-3": 1, "": 3}


def test_a_table8_cell_beside_the_lr_runs_is_no_candidate_lr(tmp_path):
    """Table 8's cells are recorded in the same folder as the lr runs (its own --set beside optim.lr): their
    hold-out (here the lowest) neither chooses the lr nor enters the val rows."""
    tool = load_example("base_lr")
    e40, lr = _e40_records(tmp_path, 1.20)
    _record(lr / "nuscenes-seed0-table8-m", 0, {"full": 1.0}, "--set optim.lr=2e-3 --set contrastive.m_early=0.9",
            holdout6=0.90, epochs=40, variant="full")
    text = tool.report(lr, e40, epochs=40)
    assert "Chosen on the hold-out for the full model: optim.lr=2e-3." in text and "m_early" not in text
    assert tool.chosen_full(lr, e40, 40) == "optim.lr=2e-3"
    assert tool.lr_only({"": 1, "optim.lr=2e-3": 2, "optim.lr=2e-3 loss.lambda2=0.5": 3}) == {"": 1, "optim.lr=2e-3": 2}


def test_make_results_builds_the_40_epoch_own_lr_section_with_the_full_models_choice(tmp_path):
    """docs/ablations/e40-lr gives its section after the 40-epoch one; the full model's lr is the one its own
    seed-0 hold-out prefers, here its 4e-3 record (1.05 < 1.15), so the rule is held against that."""
    tool = load_example("base_lr")
    e40, lr = _e40_records(tmp_path, 1.05)
    assert tool.chosen_full(lr, e40, 40) == ""
    with pytest.raises(SystemExit, match="no hold-out record of the full model"):
        tool.chosen_full(lr, tmp_path / "none", 40)
    _record(lr / "nuscenes-seed1-full-lr2e-3", 1, {"full": 1.1}, "--set optim.lr=2e-3", epochs=40)
    text = regenerate_section(tmp_path, "table6_nuscenes_e40_lr", "## Table 6 on nuScenes at 40 epochs: a",
                              "## Table 8 on nuScenes: b")
    assert text.index("## Table 6 on nuScenes at 40 epochs: a") \
        < text.index("## Table 6 on nuScenes at 40 epochs, each at its own lr:") < text.index("## Table 8")
    assert "--epochs 40`)." in text and "--full" not in text           # full is compared at its 4e-3 record
    assert "the base at optim.lr=2e-3 has 1 val seed(s) and full, Table 6 (lr 4e-3) 1" in text
    assert "Hold-out minADE_10 by epoch at 2e-3" in text
    assert "The other variants at the same lr" not in text          # base and full alone so far


def test_the_40_epoch_own_lr_section_grows_the_other_variants_once_recorded(tmp_path):
    """A variant beyond base and full at 2e-3 and 40 epochs adds Table 6 at that lr: noTA 1.4, 1.3 against full
    1.2, 1.1 differs by 0.2, two standard errors 2 * sqrt(0.005 / 2 + 0.005 / 2) = 0.141; a 12-epoch or 4e-3 record
    stays out."""
    tool = load_example("table6_nuscenes")
    e40, lr = _e40_records(tmp_path, 1.05)
    _record(lr / "nuscenes-seed1-full-lr2e-3", 1, {"full": 1.1}, "--set optim.lr=2e-3", epochs=40)
    for seed, v in ((0, 1.4), (1, 1.3)):
        _record(lr / f"nuscenes-seed{seed}-noTA-lr2e-3", seed, {"noTA": v}, "--set optim.lr=2e-3", epochs=40)
    _record(lr / "nuscenes-seed2-noTA-12", 2, {"noTA": 9.0}, "--set optim.lr=2e-3")
    _record(lr / "nuscenes-seed2-noTA-4e-3", 2, {"noTA": 9.0}, epochs=40)
    assert sorted(tool.seed_records(lr, 40, "optim.lr=2e-3")) == [0, 1]
    text = regenerate_section(tmp_path, "table6_nuscenes_e40_lr", "## Table 6 on nuScenes at 40 epochs: a",
                              "## Table 8 on nuScenes: b")
    assert "tools/table6_nuscenes.py docs/ablations/e40-lr --epochs 40 --settings optim.lr=2e-3" in text
    assert "| B noTA | 2 | 1.350±0.071 / 2.700±0.141 |" in text
    assert "| B noTA | +0.200 ± 0.141 **yes** / +0.400 ± 0.283 **yes** |" in text


def test_the_reproduces_section_reads_each_table6_run_set_by_the_rule(tmp_path):
    """12 epochs at 4e-3: base 1.0, 1.2 against full 0.5, 0.7 is +0.5 beyond 2 SE (0.283) and 50 %, so the target is
    met; noMoCo at the base's figures helps (MoCo), noTA at full's neither. 40 epochs, each at its own lr (2e-3 for
    both by their seed-0 hold-outs, 1.10 < 1.44 and 1.15 < 1.20): base 1.3, 1.2 against full 1.2, 1.1 is +0.1,
    inside 2 SE (0.141), so not met; noIC has one seed and is not read."""
    e40, lr = _e40_records(tmp_path, 1.20)
    for seed, (base, full) in enumerate(((1.0, 0.5), (1.2, 0.7))):
        _record(tmp_path / f"nuscenes-seed{seed}", seed, {"base": base, "full": full, "noMoCo": base, "noTA": full})
    _record(lr / "nuscenes-seed1-base-lr2e-3", 1, {"base": 1.2}, "--set optim.lr=2e-3", epochs=40)
    _record(lr / "nuscenes-seed1-full-lr2e-3", 1, {"full": 1.1}, "--set optim.lr=2e-3", epochs=40)
    _record(lr / "nuscenes-seed0-noIC-lr2e-3", 0, {"noIC": 1.3}, "--set optim.lr=2e-3", epochs=40)
    text = regenerate_section(tmp_path, "reproduces_nuscenes", "## Table 5: a", "## Table 6: ablations (b)")
    assert text.index("## Table 5: a") < text.index("## AMD's components on nuScenes: what reproduces") \
        < text.index("## Table 6: ablations")
    assert ("| 12 epochs, both at 4e-3 (Table 6) | 2 / 2 | +0.500 ± 0.283 / +1.000 ± 0.566 | yes | helps: MoCo; "
            "hurts: none (of TA, MoCo at 2 seeds or more) |") in text
    assert "| 40 epochs, both at 4e-3 | 1 / 1 | needs two seeds of each | | |" in text
    assert ("| 40 epochs, each at its own lr (base 2e-3, full 2e-3) | 2 / 2 | +0.100 ± 0.141 / +0.200 ± 0.283 | no | "
            "no variant at 2 seeds yet |") in text
    assert "The target is met in 1 of the 2 run sets with two seeds or more of A and F." in text
