"""tools/seed_spread.py: each recipe's test figures over its recorded seeds, mean ± std by hand."""

import json

from example_scripts import load_example


def _record(root, name, seed, part, ade, fde):
    d = root / f"{name}-seed{seed}"
    (d / "report").mkdir(parents=True)
    records = [{"model": "amd", "part": part, "horizon_s": h, "k": k, "subset": sub, "n": 9,
                "minADE": ade * (h / 4.8), "minFDE": fde * (h / 4.8), "MR": 0.1 * seed}
               for h in (2.4, 4.8) for k in (1, 5, 20) for sub in ("all", "top_1pct")]
    (d / "report" / "report.json").write_text(json.dumps({"records": records}))
    (d / "schedule.json").write_text(json.dumps({"recipe": name, "seed": seed, "test_part": part}))


def test_seeds_and_their_spread(tmp_path):
    tool = load_example("seed_spread")
    _record(tmp_path, "eth-ucy-hotel", 1, "hotel/test", 0.12, 0.18)
    _record(tmp_path, "eth-ucy-hotel", 2, "hotel/test", 0.14, 0.22)
    spread = tool.seed_figures(tmp_path)
    assert spread == {"eth-ucy-hotel": {1: [0.12, 0.18], 2: [0.14, 0.22]}}
    text = tool.table(spread, {"eth-ucy-hotel": [0.13, 0.18]})
    # mean 0.13, sample std sqrt(2 * 0.01**2 / 1) = 0.0141
    assert "| eth-ucy-hotel | minADE_20 | 1, 2 | 0.1300 ± 0.0141 | 0.1200, 0.1400 | 0.1300 |" in text
    assert "| eth-ucy-hotel | minFDE_20 | 1, 2 | 0.2000 ± 0.0283 |" in text


def test_vehicle_figures_are_minade5_minfde1_mr5():
    tool = load_example("seed_spread")
    records = [{"part": "val", "subset": "all", "horizon_s": 6.0, "k": k, "minADE": k, "minFDE": 10 * k, "MR": k / 10}
               for k in (1, 5, 10)]
    assert tool.figures(records, "val", True) == [5, 10, 0.5]


def test_shipped_figures_read_from_the_zoo(monkeypatch):
    """The shipped models' own test figures: K = 20 for a pedestrian model, minADE_5 / minFDE_1 / MR_5 for nuScenes
    (the shipped nuScenes ensemble records minADE_5 1.45 and MR_5 0.52 at 6 s, README's table)."""
    monkeypatch.delenv("AMD_ZOO_DIR", raising=False)                  # the models the package ships
    tool = load_example("seed_spread")
    figures = tool.shipped_figures(["eth-ucy-hotel", "nuscenes", "no-such-model"])
    assert sorted(figures) == ["eth-ucy-hotel", "nuscenes"]
    assert len(figures["eth-ucy-hotel"]) == 2 and 0 < figures["eth-ucy-hotel"][0] < figures["eth-ucy-hotel"][1]
    assert len(figures["nuscenes"]) == 3
    assert round(figures["nuscenes"][0], 2) == 1.45 and round(figures["nuscenes"][2], 2) == 0.52


def test_make_results_builds_the_seeds_section_before_table5(tmp_path, monkeypatch):
    import sys

    _record(tmp_path / "docs" / "seeds", "eth-ucy-hotel", 1, "hotel/test", 0.12, 0.18)
    _record(tmp_path / "docs" / "seeds", "eth-ucy-hotel", 2, "hotel/test", 0.14, 0.22)
    make_results = load_example("make_results")
    monkeypatch.setattr(sys.modules["results_zoo"], "REPO", tmp_path)         # as if the records were in git
    out = tmp_path / "results.md"
    out.write_text("# R\n\n## Shipped models\n\ns\n\n## Table 5: x\n\nt\n")
    make_results.main(["--ablations", str(tmp_path / "univ"), "--sections", "seeds", "--out", str(out)])
    text = out.read_text()
    assert text.index("## Shipped models") < text.index("## Seeds:") < text.index("## Table 5:")
    assert "| eth-ucy-hotel | minADE_20 | 1, 2 | 0.1300 ± 0.0141 | 0.1200, 0.1400 | - |" in text


def test_the_shipped_model_is_seed_0_unless_a_retrain_does_not_reproduce_it(tmp_path):
    """hotel's retrain at seed 0 lands 0.003 / 0.004 from its shipped model (within 0.005 m): seed 0 is the shipped
    model, in every pedestrian recipe, and the mean of (0.130, 0.12, 0.14) is 0.13; nuScenes' seed 0 is its own run.
    A retrain 0.006 off fails the check: then the spread is of the retrains, and zara1 has no seed 0 yet."""
    tool = load_example("seed_spread")
    shipped = {"eth-ucy-hotel": [0.130, 0.180], "eth-ucy-zara1": [0.2, 0.4], "nuscenes": [1.45, 7.26, 0.52]}
    spread = {"eth-ucy-hotel": {0: [0.133, 0.184], 1: [0.12, 0.18], 2: [0.14, 0.22]},
              "eth-ucy-zara1": {1: [0.21, 0.41]}, "nuscenes": {0: [1.5, 7.5, 0.6]}}
    seeds, from_shipped = tool.with_shipped_seed0(spread, shipped)
    assert from_shipped == {"eth-ucy-hotel", "eth-ucy-zara1"}
    assert seeds["eth-ucy-hotel"][0] == [0.130, 0.180] and seeds["eth-ucy-zara1"] == {0: [0.2, 0.4], 1: [0.21, 0.41]}
    assert seeds["nuscenes"] == {0: [1.5, 7.5, 0.6]}
    text = tool.report(spread, shipped)
    assert ("| eth-ucy-hotel | minADE_20 | 0 (shipped), 1, 2 | 0.1300 ± 0.0100 | 0.1300, 0.1200, 0.1400 | 0.1300 |"
            in text)
    assert ("- eth-ucy-hotel retrained at seed 0: minADE_20 0.1330 against 0.1300, minFDE_20 0.1840 against 0.1800 "
            "shipped; it reproduces the shipped model within 0.005 m, so seed 0 is the shipped model") in text
    spread["eth-ucy-hotel"][0] = [0.136, 0.180]
    seeds, from_shipped = tool.with_shipped_seed0(spread, shipped)
    assert not from_shipped and seeds["eth-ucy-hotel"][0] == [0.136, 0.180] and 0 not in seeds["eth-ucy-zara1"]
    assert "it does not reproduce it within 0.005 m, so every recipe's seed 0 is retrained" in tool.report(spread,
                                                                                                          shipped)


def test_the_eth_ucy_mean_row_once_all_five_scenes_share_a_seed():
    """Shipped (seed 0) means over the five scenes: (0.3+0.1+0.2+0.2+0.2)/5 = 0.2, (0.5+0.2+0.4+0.3+0.1)/5 = 0.3;
    seed 1: (0.4+0.1+0.3+0.2+0.0)/5 = 0.2, (0.6+0.2+0.5+0.3+0.4)/5 = 0.4. Hotel's seed 2 is not shared, so the row
    is over seeds 0 and 1: minFDE_20 0.35 ± sqrt(2 * 0.05**2) = 0.0707. It comes last, after the scenes."""
    tool = load_example("seed_spread")
    shipped = {"eth-ucy-eth": [0.3, 0.5], "eth-ucy-hotel": [0.1, 0.2], "eth-ucy-univ": [0.2, 0.4],
               "eth-ucy-zara1": [0.2, 0.3], "eth-ucy-zara2": [0.2, 0.1]}
    spread = {"eth-ucy-eth": {1: [0.4, 0.6]}, "eth-ucy-hotel": {1: [0.1, 0.2], 2: [0.1, 0.3]},
              "eth-ucy-univ": {1: [0.3, 0.5]}, "eth-ucy-zara1": {1: [0.2, 0.3]}, "eth-ucy-zara2": {1: [0.0, 0.4]}}
    rows = tool.report(spread, shipped).splitlines()
    assert rows[-2] == ("| eth-ucy mean of 5 scenes | minADE_20 | 0 (shipped), 1 | 0.2000 ± 0.0000 | 0.2000, 0.2000 "
                        "| 0.2000 |")
    assert rows[-1] == ("| eth-ucy mean of 5 scenes | minFDE_20 | 0 (shipped), 1 | 0.3500 ± 0.0707 | 0.3000, 0.4000 "
                        "| 0.3000 |")
    assert tool.mean_sentence(spread, shipped).startswith(
        "Over seeds 0, 1 (the shipped models are seed 0; seed 0 fixed before any run) the ETH/UCY average "
        "minADE20/minFDE20 is 0.2000 ± 0.0000 / 0.3500 ± 0.0707 m (mean ± std;")
    spread["eth-ucy-hotel"][0] = [0.101, 0.201]   # a seed-0 retrain within 0.005 m: named; the figures stand
    assert ("(the shipped models are seed 0, which a retrain of hotel reproduces within 0.005 m; seed 0 fixed "
            "before any run) the ETH/UCY average minADE20/minFDE20 is 0.2000 ± 0.0000 / 0.3500 ± 0.0707 m"
            ) in tool.mean_sentence(spread, shipped)
    del spread["eth-ucy-univ"]
    assert "mean of 5 scenes" not in tool.report(spread, shipped)
    assert tool.mean_sentence(spread, shipped) == ""


def test_the_nuscenes_sentence_gives_the_single_run_spread_beside_the_shipped_ensemble():
    tool = load_example("seed_spread")
    spread = {"nuscenes": {0: [1.4, 7.0, 0.50], 1: [1.6, 7.4, 0.54]}}
    # mean 1.5 / 7.2 / 0.52; sample std sqrt(2 * 0.1**2) = 0.1414, sqrt(2 * 0.2**2) = 0.2828, 0.0283
    assert tool.vehicle_sentence(spread, {"nuscenes": [1.45, 7.26, 0.52]}) == (
        "One run of the nuScenes recipe over seeds 0, 1 gives minADE5 / minFDE1 / MR5 1.5000 ± 0.1414 / "
        "7.2000 ± 0.2828 / 0.5200 ± 0.0283 on val (mean ± std; the shipped ensemble, chosen over one run on the scene "
        "hold-out of train by a rule written first: 1.4500 / 7.2600 / 0.5200).")
    assert tool.vehicle_sentence({"nuscenes": {0: [1.4, 7.0, 0.5]}}, {}) == ""
