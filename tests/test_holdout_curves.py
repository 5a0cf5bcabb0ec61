"""tools/holdout_curves.py: a run's hold-out curve recorded, and seed means per epoch, by hand."""

import json

from example_scripts import load_example


def _metrics(path, ades):
    rows = ["epoch,step,val_min_ade,val_min_fde,lr"]
    rows += [f"{e},{100 * e},{a},{2 * a},0.001" for e, a in enumerate(ades, 1)]
    path.write_text("\n".join(rows) + "\n")


def test_record_then_table(tmp_path):
    tool = load_example("holdout_curves")
    for seed, (base, full) in enumerate([([3.0, 2.0, 1.5], [2.0, 1.6, 1.7]), ([2.0, 1.0, 1.5], [1.0, 1.4, 1.1])]):
        rec = tmp_path / f"nuscenes-seed{seed}"
        rec.mkdir()
        (rec / "schedule.json").write_text(json.dumps({"dataset": "nuscenes", "seed": seed}))
        for name, ades in (("base", base), ("full", full)):
            _metrics(tmp_path / f"{name}{seed}.csv", ades)
            assert tool.record_curve(tmp_path / f"{name}{seed}.csv", rec / "curves" / f"{name}.csv") == 3
    assert (tmp_path / "nuscenes-seed0" / "curves" / "full.csv").read_text().splitlines()[1] == "1,2.0,4.0"
    data = tool.curves(tmp_path)
    assert data["base"] == {0: {1: 3.0, 2: 2.0, 3: 1.5}, 1: {1: 2.0, 2: 1.0, 3: 1.5}}
    text = tool.table(data, [1, 3, 4])
    # base: epoch 1 mean 2.5, epoch 3 mean 1.5, epoch 4 reached by no seed; best 1.5 (epoch 3) and 1.0 (epoch 2)
    assert "| base | 0, 1 | 2.500 | 1.500 |  | 1.250 (3, 2) |" in text
    # full: best 1.6 (epoch 2) and 1.0 (epoch 1)
    assert "| full | 0, 1 | 1.500 | 1.400 |  | 1.300 (2, 1) |" in text


def test_skips_epochs_without_validation(tmp_path):
    tool = load_example("holdout_curves")
    (tmp_path / "m.csv").write_text("epoch,val_min_ade,val_min_fde\n1,,\n2,1.5,3.0\n")
    assert tool.record_curve(tmp_path / "m.csv", tmp_path / "c.csv") == 1
    assert (tmp_path / "c.csv").read_text().splitlines() == ["epoch,val_min_ade,val_min_fde", "2,1.5,3.0"]
