"""tools/holdout_choice.py: the screens' rule on seed means of hold-out records, by hand."""

import json

from example_scripts import load_example


def _record(root, name, seed, settings, top5, top1=1.0, all6=2.0, epochs=12):
    d = root / name
    d.mkdir(parents=True)
    (d / "schedule.json").write_text(json.dumps({"dataset": "nuscenes", "seed": seed, "settings": settings,
                                                 "epochs": epochs}))
    lines = []
    for h in (2.0, 6.0):
        rec = {"checkpoint": f"OUT/seed{seed}/full/best.pt", "horizon_s": h, "k": 10,
               "top1": [top1, 2 * top1, 29], "top5": [top5, 2 * top5, 146], "all": [all6 / 3, all6, 2937]}
        if h == 6.0:
            rec["all"] = [all6, 2 * all6, 2937]
        lines.append(json.dumps(rec))
    (d / "holdout.jsonl").write_text("\n".join(lines) + "\n")


def test_seed_means_and_the_rule(tmp_path):
    tool = load_example("holdout_choice")
    _record(tmp_path / "retrain", "nuscenes-seed0-full", 0, "", 0.70)
    _record(tmp_path / "retrain", "nuscenes-seed1-full", 1, "", 0.72)
    _record(tmp_path, "nuscenes-seed0-table8", 0, "--set loss.lambda2=0.5", 0.66, top1=0.9)
    _record(tmp_path, "nuscenes-seed1-table8", 1, "--set loss.lambda2=0.5", 0.70, top1=0.9, all6=2.01)
    _record(tmp_path / "e40", "nuscenes-seed0-full", 0, "", 0.50, epochs=40)   # a longer schedule: never pooled
    records = tool.holdout_records(tmp_path)
    assert sorted(records) == ["", "epochs=40", "loss.lambda2=0.5"]
    inc, cha = tool.seed_means(records[""]), tool.seed_means(records["loss.lambda2=0.5"])
    assert abs(inc[(2.0, "top5")][0] - 0.71) < 1e-12 and abs(cha[(2.0, "top5")][1] - 1.36) < 1e-12
    assert tool.verdict(cha, inc) == (True, [])          # All @ 6 s 2.005 against 2.0: within 1 %
    wins, why = tool.verdict(inc, cha)
    assert not wins and len(why) == 2                    # the other way round: worse on Top 5 % and Top 1 %
    assert "| defaults | 0, 1 | 1.000 / 2.000 | 0.710 / 1.420 |" in tool.table(records, ["", "loss.lambda2=0.5"])
    each = tool.table(records, [""], each_seed=True).splitlines()
    assert [line.split(" | ")[1:3] for line in each[2:]] == [["0, 1", "1.000 / 2.000"], ["0", "1.000 / 2.000"],
                                                             ["1", "1.000 / 2.000"]]
    assert "| 0 | 1.000 / 2.000 | 0.700 / 1.400 |" in each[3] and "| 1 | 1.000 / 2.000 | 0.720 / 1.440 |" in each[4]


def test_make_results_builds_the_40_epoch_screens_section(tmp_path):
    """docs/ablations/e40-screens: each reading's seed against full's 40-epoch seeds at 2e-3, with the rule's
    verdict; a 12-epoch record stays out."""
    from example_scripts import regenerate_section
    lr = "--set optim.lr=2e-3"
    _record(tmp_path / "e40-lr", "nuscenes-seed0-full-lr2e-3", 0, lr, 0.70, epochs=40)
    _record(tmp_path / "e40-lr", "nuscenes-seed1-full-lr2e-3", 1, lr, 0.74, epochs=40)
    _record(tmp_path, "nuscenes-seed0", 0, "", 0.10)                                   # 12 epochs
    before, after = "## Table 8 on nuScenes: a", "## Fig. 4 on nuScenes: b"
    assert "hold-out screens" not in regenerate_section(tmp_path, "screens_nuscenes_e40", before, after)
    _record(tmp_path / "e40-screens", "nuscenes-seed0-lab-lr2e-3", 0, lr + " --set loss.lambda2=0.5", 0.71,
            top1=0.9, epochs=40)
    _record(tmp_path / "e40-screens", "nuscenes-seed0-ta-lr2e-3", 0, lr + " --set contrastive.augment.query_p=0.5",
            0.60, top1=1.1, epochs=40)
    text = regenerate_section(tmp_path, "screens_nuscenes_e40", before, after)
    assert text.index(before) < text.index("## The two readings at 40 epochs and 2e-3:") < text.index(after)
    assert "| epochs=40 optim.lr=2e-3 | 0, 1 | 1.000 / 2.000 | 0.720 / 1.440 |" in text
    # lab: Top 5 % 0.71 < 0.72 on both figures, Top 1 % 0.9 < 1.0: passes; ta: Top 1 % 1.1 above on both
    assert "- loss.lambda2=0.5: passes the screen" in text
    assert "- contrastive.augment.query_p=0.5: does not pass: lower on no Top 1 % figure at 2 s" in text
