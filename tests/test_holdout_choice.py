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
