"""tools/diagnostics_nuscenes.py: the component diagnostics of recorded runs, seed means by hand."""

import json

from example_scripts import load_example

HEAD = ("epoch,step,val_min_ade,val_min_fde,moco,dcl,moco_chance,dcl_chance,grad_ratio,grad_cos,label_nmi_top5,"
        "label_small_share,label_small_top1,queue_top5,hard_top5_tail,hard_top5_head,dcl_pos_tail,dcl_pos_head")


def _run(tmp_path, name, seed, variant, rows, settings=""):
    """A record `name` of `variant` at `seed` whose curve comes from a metrics.csv of `rows` (after epoch, step)."""
    rec = tmp_path / name
    rec.mkdir()
    (rec / "schedule.json").write_text(json.dumps({"dataset": "nuscenes", "seed": seed, "settings": settings}))
    metrics = tmp_path / f"{name}-{variant}.csv"
    metrics.write_text(HEAD + "\n" + "".join(f"{e},{10 * e},{r}\n" for e, r in enumerate(rows, 1)))
    load_example("holdout_curves").record_curve(metrics, rec / "curves" / f"{variant}.csv")


def test_seed_means_of_each_figure_and_off_terms(tmp_path):
    tool = load_example("diagnostics_nuscenes")
    full0 = ["2.0,4.0,1.0,0,5.5,8.3,0.5,0.1,0.001,0.1,0.1,0.05,0.05,0.05,,",
             "1.5,3.0,0.2,10.0,5.5,8.3,0.1,0.0,0.003,0.08,0.06,0.05,0.07,0.05,220,210"]
    full1 = ["2.0,4.0,2.0,0,5.5,8.3,0.7,0.3,0.003,0.1,0.1,0.05,0.05,0.05,,",
             "1.4,2.8,0.4,9.0,5.5,8.3,0.3,0.2,0.005,0.1,0.1,0.05,0.09,0.05,200,230"]
    _run(tmp_path, "nuscenes-seed0-full", 0, "full", full0)
    _run(tmp_path, "nuscenes-seed1-full", 1, "full", full1)
    _run(tmp_path, "nuscenes-seed0-base", 0, "base", ["2.0,4.0,0,0,,,,,,,,,,,,", "1.5,3.0,0,0,,,,,,,,,,,,"])
    _run(tmp_path, "nuscenes-seed0-table8-x", 0, "full", [",".join(["9"] * 16)] * 2)   # Table 8's, not full's seed
    text = tool.table(tmp_path, [1, 2, 3])
    # epoch 1: moco (1 + 2) / 2 = 1.5, DCL not trained yet, ratio (0.5 + 0.7) / 2 = 0.6, cos 0.2, NMI 0.002
    assert "| full | 1 | 0, 1 | 1.50 / 5.50 | off | 0.600 / 0.200 | 0.0020 | 0.100 / 0.100 | 0.050 | " \
           "0.050 / 0.050 |  |" in text
    # epoch 2: dcl 9.5, ratio 0.2, cos 0.1, NMI 0.004, smallest clusters 0.09 / 0.08, hard 0.08, |P| 210 / 220
    assert "| full | 2 | 0, 1 | 0.30 / 5.50 | 9.50 / 8.30 | 0.200 / 0.100 | 0.0040 | 0.090 / 0.080 | 0.050 | " \
           "0.080 / 0.050 | 210 / 220 |" in text
    assert "| base |" not in text                                   # no contrastive part, no row
    assert "| full | 3 |" not in text and "9.00" not in text      # no seed reached epoch 3; Table 8 stays out


def test_records_at_other_settings_are_rows_of_their_own(tmp_path):
    """Two screens, each the full model at seed 0 with its own settings: two rows, named by what differs."""
    tool = load_example("diagnostics_nuscenes")
    row = "1.5,3.0,0.2,{dcl},5.5,8.3,0.1,0.0,0.003,0.08,0.06,0.05,0.07,0.05,220,210"
    _run(tmp_path, "nuscenes-seed0-lab", 0, "full", [row.format(dcl=8.0)], "--set optim.lr=2e-3 --set loss.lambda2=0.5")
    _run(tmp_path, "nuscenes-seed0-ta", 0, "full", [row.format(dcl=9.0)], "--set optim.lr=2e-3 --set x.query_p=0.5")
    text = tool.table(tmp_path, [1])
    assert "| full loss.lambda2=0.5 | 1 | 0 | 0.20 / 5.50 | 8.00 / 8.30 |" in text
    assert "| full x.query_p=0.5 | 1 | 0 | 0.20 / 5.50 | 9.00 / 8.30 |" in text
