"""The shipped-model machinery (amdcli/zoo): pack a tiny run trained here into a temporary zoo, list it, load it
with weights_only and its checksum, refuse a tampered file, resolve `--checkpoint NAME`, pick a model for_data,
and reproduce the recorded slice check from the raw data (the example ETH/UCY set)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from amdcli.artifact.recipe import MISS_COST_M
from amdcli.cli import app
from amdcli.data.samples import SampleSet
from amdcli.predict.speed_norm import speed_reference
from amdcli.errors import AmdInputError
from amdcli.evaluate.run import EvaluateConfig, run_evaluate
from amdcli.predict.predictions_io import load_predictions
from amdcli.predict.predictors import AMDPredictor
from amdcli.predict.run import PredictConfig, run_predict
from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy
from amdcli.preprocess.example import write_example
from amdcli.train.run import run_training
from amdcli.zoo import for_data, get, list_models
from amdcli.zoo.check import preprocess_slice, rescore
from amdcli.artifact.index import ZOO_ENV, ZooModel, write_index
from example_scripts import load_example as _load

ship_run = _load("zoo_pack").ship_run
from amdcli.artifact.shipped_file import file_sha256, read_shipped, write_shipped
from command_stubs import write_stub
from example_scripts import load_example
from test_train_fixtures import TINY

runner = CliRunner()
REPO = Path(__file__).resolve().parents[1]
NAME = "tiny-plaza"


@pytest.fixture(scope="module")
def packed(tmp_path_factory):
    """A tiny run on the example ETH/UCY data (split plaza), its test report, and the zoo it was shipped into."""
    tmp = tmp_path_factory.mktemp("zoo")
    raw = write_example(tmp / "raw")
    data = tmp / "data"
    preprocess_eth_ucy(raw, data, EthUcyConfig(workers=1), quiet=True)
    run = tmp / "runs" / "plaza"
    run_training(data, run, overrides=TINY + ["epochs=1", "data.limit_train=96", "data.limit_val=32",
                                              "data.train_part='plaza/train'", "seed=3"], quiet=True)
    test = data / "plaza" / "test"
    preds = tmp / "preds" / "amd.parquet"
    run_predict(test, preds, PredictConfig(), run / "best.pt", quiet=True)
    run_predict(test, tmp / "preds" / "cv.parquet", PredictConfig(model="cv"), quiet=True)
    run_evaluate([preds, tmp / "preds" / "cv.parquet"], test, tmp / "report", EvaluateConfig(figures=False),
                 quiet=True)
    zoo = tmp / "zoo"
    rc = load_example("ship_model").main([str(run), NAME, "--test-report", str(tmp / "report" / "report.json"),
                                          "--zoo", str(zoo), "--scene", "plaza", "--commit", "abc123"])
    assert rc == 0
    return {"tmp": tmp, "raw": raw, "data": data, "run": run, "test": test, "preds": preds, "zoo": zoo}


def test_listed_with_checksum_provenance_and_metrics(packed):
    (m,) = list_models(packed["zoo"])
    assert (m.name, m.dataset, m.scene, m.path.name) == (NAME, "eth-ucy", "plaza", f"{NAME}.amdw")
    assert m.sha256 == file_sha256(m.path)
    p = m.provenance
    assert (p["commit"], p["train_part"], p["val_part"], p["seed"]) == ("abc123", "plaza/train", "plaza/val", 3)
    assert p["schedule"]["epochs"] == 1 and p["schedule"]["batch_size"] == 32 and p["schedule"]["steps"] == 3
    assert "/" not in p["run"] and p["checkpoint"] == "best.pt"
    assert m.test_parts == ["plaza/test"] and m.metrics["samples"] == {"plaza/test": 551}
    report = json.loads((packed["tmp"] / "report" / "report.json").read_text())
    want = [{k: v for k, v in r.items() if k != "model"} for r in report["records"] if r["model"] == "amd"]
    assert m.metrics["records"] == want and want
    assert m.contract["history_steps"] == 8 and m.contract["preprocess"]["params"]["max_neighbors"] == 16


def test_weights_only_file_holds_no_training_state(packed):
    state = torch.load(get(NAME, packed["zoo"]).path, map_location="cpu", weights_only=True)
    assert not {"optimizer", "scheduler", "moco", "rng", "pseudo_labels", "feature_bank"} & set(state)
    assert state["format"] == "amdcli-shipped-model" and state["name"] == NAME
    best = torch.load(packed["run"] / "best.pt", map_location="cpu", weights_only=True)
    assert state["model"].keys() == best["model"].keys()
    for k, v in best["model"].items():         # floating weights stored as float16 (half the file), the rest as is
        assert torch.equal(state["model"][k], v.half() if v.is_floating_point() else v), k


def test_float16_weights_move_the_predictions_by_well_under_a_centimetre(packed):
    from amdcli.metrics import min_ade
    from amdcli.predict.run import forecast, load_samples

    run, shipped = AMDPredictor(packed["run"] / "best.pt"), AMDPredictor(get(NAME, packed["zoo"]).path)
    samples = load_samples(packed["test"], run)
    gt = torch.from_numpy(samples.arrays["target_fut"].astype(np.float64))
    mask = torch.from_numpy(samples.arrays["target_fut_mask"])
    full, half = (torch.from_numpy(forecast(samples, PredictConfig(), p, False)[0].loc) for p in (run, shipped))
    assert abs(float(min_ade(full, gt, mask).mean() - min_ade(half, gt, mask).mean())) < 1e-3


def test_shipped_file_predicts_as_its_run(packed, tmp_path, monkeypatch):
    """By name, the shipped file predicts as its run does with the weights rounded to float16."""
    from amdcli.artifact.shipped_file import stored_weights

    monkeypatch.setenv(ZOO_ENV, str(packed["zoo"]))
    out, rounded = tmp_path / "named.parquet", tmp_path / "rounded.pt"
    res = runner.invoke(app, ["predict", str(packed["test"]), "--checkpoint", NAME, "--out", str(out)])
    assert res.exit_code == 0, res.output
    best = torch.load(packed["run"] / "best.pt", map_location="cpu", weights_only=True)
    best["model"] = {k: v.float() if v.is_floating_point() else v for k, v in stored_weights(best["model"]).items()}
    torch.save(best, rounded)
    run_predict(packed["test"], tmp_path / "run.parquet", PredictConfig(), rounded, quiet=True)
    a, b = load_predictions(out), load_predictions(tmp_path / "run.parquet")
    np.testing.assert_array_equal(a.sample_id, b.sample_id)
    np.testing.assert_allclose(a.prob, b.prob, atol=1e-12)
    np.testing.assert_allclose(a.xy, b.xy, atol=1e-9)
    assert a.meta["checkpoint"].endswith(f"{NAME}.amdw")


def test_name_resolution_refuses_unknown_names(packed, tmp_path, monkeypatch):
    monkeypatch.setenv(ZOO_ENV, str(packed["zoo"]))
    res = runner.invoke(app, ["predict", str(packed["test"]), "--checkpoint", "nope", "--out", str(tmp_path / "p.parquet")])
    assert res.exit_code == 2 and "not a shipped model name" in res.output and NAME in res.output
    assert not (tmp_path / "p.parquet").exists()
    with pytest.raises(AmdInputError, match=f"no shipped model named 'nope'.*{NAME}"):
        get("nope", packed["zoo"])


def test_amd_models_lists_the_zoo(packed, monkeypatch):
    monkeypatch.setenv(ZOO_ENV, str(packed["zoo"]))
    res = runner.invoke(app, ["models"], env={"COLUMNS": "80"})
    assert res.exit_code == 0 and NAME in res.output and "plaza/test" in res.output, res.output
    assert max(len(line) for line in res.output.splitlines()) <= 80
    res = runner.invoke(app, ["models", "--json"])
    assert json.loads(res.output)[0]["name"] == NAME
    monkeypatch.setenv(ZOO_ENV, str(packed["tmp"] / "empty"))
    res = runner.invoke(app, ["models"])
    assert res.exit_code == 0 and "no models shipped yet" in res.output


def _one_error(res, needle):
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and needle in lines[0], res.output


def test_tampered_file_refused(packed, tmp_path):
    zoo = tmp_path / "zoo"
    shutil.copytree(packed["zoo"], zoo)
    path = zoo / f"{NAME}.amdw"
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    args = ["predict", str(packed["test"]), "--out", str(tmp_path / "p.parquet"), "--checkpoint"]
    _one_error(runner.invoke(app, args + [str(path)]), "checksum does not match")
    # weights changed and re-saved consistently for torch, outside any index: the weight digest catches it
    state = torch.load(packed["zoo"] / f"{NAME}.amdw", weights_only=True)
    first = next(iter(state["model"]))
    state["model"][first] = state["model"][first] + 1
    alone = tmp_path / "alone" / f"{NAME}.amdw"
    alone.parent.mkdir()
    torch.save(state, alone)
    _one_error(runner.invoke(app, args + [str(alone)]), "weights do not match")
    state["format"] = "something-else"
    torch.save(state, alone)
    _one_error(runner.invoke(app, args + [str(alone)]), "not an amdcli shipped model")


def test_contract_mismatch_refused(packed, tmp_path):
    state = torch.load(packed["zoo"] / f"{NAME}.amdw", weights_only=True)
    path = tmp_path / f"{NAME}.amdw"
    edited = {**state, "dt_s": 0.5}             # a copy with no index beside it: its records are sealed too
    torch.save(edited, path)
    with pytest.raises(AmdInputError, match="records .* do not match their recorded sha256"):
        read_shipped(path)
    torch.save({k: v for k, v in state.items() if k != "meta_sha256"}, path)
    with pytest.raises(AmdInputError, match="records no metadata checksum"):
        read_shipped(path)
    state["contract"]["future_steps"] = 99
    write_shipped(state, path)                  # re-sealed: the contract check itself
    with pytest.raises(AmdInputError, match="contract future_steps 99"):
        read_shipped(path)
    del state["metrics"]
    write_shipped(state, path)
    with pytest.raises(AmdInputError, match="lacks metrics"):
        read_shipped(path)


def test_ship_refuses_an_existing_name_and_a_missing_report(packed, tmp_path):
    report = packed["tmp"] / "report" / "report.json"
    with pytest.raises(AmdInputError, match="already ships a model named"):
        ship_run(packed["run"], NAME, report, zoo=packed["zoo"])
    with pytest.raises(AmdInputError, match="no such report"):
        ship_run(packed["run"], "other", tmp_path / "none.json", zoo=packed["zoo"])
    with pytest.raises(AmdInputError, match="model name"):
        ship_run(packed["run"], "../up", report, zoo=packed["zoo"])


def test_slice_check_reproduced_from_the_raw_data(packed, tmp_path):
    """The shipped model's recorded check: preprocess only its scenes again, predict, score -> same figures."""
    m = get(NAME, packed["zoo"])
    check = m.metrics["check"]
    assert len(check["sample_ids"]) == 64 and check["scenes"] == ["plaza"]
    part = preprocess_slice(m.contract, check, packed["raw"], tmp_path)
    got = rescore(AMDPredictor(m.path), part, check)
    for metric, by_k in check["scores"].items():
        for k, value in by_k.items():
            assert abs(got[metric][k] - value) <= check["tolerance_m"], (metric, k)


def _entry(name, dataset, scene):
    return {"name": name, "file": f"{name}.amdw", "sha256": "0" * 64, "dataset": dataset, "scene": scene}


def test_for_data_picks_the_model_that_fits(tmp_path):
    write_index([_entry("nuscenes", "nuscenes", None), _entry("eth-ucy-zara1", "eth-ucy", "zara1"),
                 _entry("eth-ucy-eth", "eth-ucy", "eth"), _entry("eth-ucy-all", "eth-ucy", None)], tmp_path)
    pick = lambda *a: (for_data(*a, root=tmp_path) or None) and for_data(*a, root=tmp_path).name  # noqa: E731
    assert pick("nuscenes", None) == "nuscenes"
    assert pick("eth-ucy", "zara1") == "eth-ucy-zara1" and pick("eth-ucy", "zara1/test") == "eth-ucy-zara1"
    assert pick("eth-ucy", "eth") == "eth-ucy-eth"
    assert pick("eth-ucy", None) == "eth-ucy-all" and pick("eth-ucy", "plaza/test") == "eth-ucy-all"
    assert pick("synthetic", None) == "eth-ucy-all"                  # new pedestrian data: the all-scenes model
    assert pick("eth-ucy", "hotel") is None                          # never the all-scenes model on its own test
    assert [m.name for m in list_models(tmp_path)][0] == "eth-ucy-eth"
    write_index([], tmp_path)
    assert for_data("nuscenes", None, root=tmp_path) is None and for_data("eth-ucy", "zara1", root=tmp_path) is None


def test_nuscenes_slice_preprocessing_matches_the_whole_part(tmp_path):
    """The check re-preprocesses only the slice's scenes: on nuScenes (neighbours and lanes are per scene)
    that gives the samples of the whole part bit for bit."""
    from dataclasses import asdict

    from amdcli.data.samples import SampleSet
    from amdcli.preprocess.nuscenes import NuScenesConfig, preprocess_nuscenes
    from conftest import real_data

    raw = real_data("nuscenes_pred_agentformer", "mini")
    preprocess_nuscenes(raw, tmp_path / "full", NuScenesConfig(workers=1), quiet=True)
    full = SampleSet.from_part(tmp_path / "full" / "val", lanes=False)
    ids = full.sample_id[:40]
    check = {"part": "val", "scenes": sorted({str(s) for s in full.scene_id[:40]}), "sample_ids": list(ids)}
    contract = {"dataset": "nuscenes", "preprocess": {"layout": "agentformer",
                                                      "params": {**asdict(NuScenesConfig()), "dt_s": 0.5}}}
    part = preprocess_slice(contract, check, raw, tmp_path / "slice")
    a, b = (SampleSet.from_part(p, sample_ids=ids) for p in (tmp_path / "full" / "val", part))
    assert list(a.sample_id) == list(b.sample_id) and len(b) == 40
    for key, value in a.arrays.items():
        np.testing.assert_array_equal(value, b.arrays[key], err_msg=key)


def test_default_out_is_named_after_the_shipped_model(packed, tmp_path, monkeypatch):
    monkeypatch.setenv(ZOO_ENV, str(packed["zoo"]))
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["predict", str(packed["test"]), "--checkpoint", NAME])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "preds" / f"plaza-test-{NAME}.parquet").is_file()


def test_retrain_command_and_results_page_from_the_zoo(packed, tmp_path, monkeypatch):
    """make_results.py --zoo over a results folder as results_from_zoo.sh leaves it: relative paths only."""
    import sys

    from amdcli.zoo.retrain import retrain_command

    m = get(NAME, packed["zoo"])
    cmd = retrain_command(m, "data/eth-ucy")
    assert cmd.startswith("amd train data/eth-ucy --train-part plaza/train --val-part plaza/val --ablation full "
                          "--seed 3 --epochs 1 ") and "--set 'model.hidden_dim=16'" in cmd, cmd
    out = tmp_path / "results"
    shutil.copytree(packed["tmp"] / "report", out / "eth-ucy" / "report")
    monkeypatch.setenv(ZOO_ENV, str(packed["zoo"]))
    res = runner.invoke(app, ["models", "--json"])
    (out / "zoo.json").write_text(res.output)
    sys.path.insert(0, str(REPO / "tools"))
    import make_results

    (tmp_path / "README.md").write_text("# readme\n")
    page = make_results.main(["--zoo", str(out), "--out", str(tmp_path / "results.md"),
                              "--readme", str(tmp_path / "README.md")])
    text = page.read_text()
    assert f"`{NAME}`" in text and "results_from_zoo.sh ../shared/data/eth_ucy" in text
    assert "amd train RESULTS/data/eth-ucy --train-part plaza/train" in text   # tools/train_zoo.sh's layout
    assert "tools/train_zoo.sh ../shared/data/eth_ucy" in text
    assert str(tmp_path) not in text and str(REPO) not in text
    assert "mean over the five scenes" in text
    assert "tools/results_from_zoo.sh" in (tmp_path / "README.md").read_text()


def test_rescore_rerecords_metrics_and_check_and_keeps_the_weights(packed, tmp_path):
    """After a change of ranking: new test metrics and slice check from a new report, same weights/provenance."""
    zoo = tmp_path / "zoo"
    shutil.copytree(packed["zoo"], zoo)
    before = get(NAME, zoo)
    preds = tmp_path / "amd.parquet"
    run_predict(packed["test"], preds, PredictConfig(ranking="probability"), before.path, quiet=True)
    run_evaluate([preds], packed["test"], tmp_path / "report", EvaluateConfig(figures=False), quiet=True)
    rc = load_example("ship_model").main(["--rescore", NAME, "--test-report",
                                          str(tmp_path / "report" / "report.json"), "--zoo", str(zoo)])
    assert rc == 0
    after = get(NAME, zoo)
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert after.metrics["records"] == [{k: v for k, v in r.items() if k != "model"} for r in report["records"]]
    assert after.metrics["records"] != before.metrics["records"]                # top-1 rows differ by ranking
    assert after.provenance == before.provenance and after.sha256 == file_sha256(after.path) != before.sha256
    new, old = read_shipped(after.path), read_shipped(before.path)
    assert all(torch.equal(new["model"][k], old["model"][k]) for k in old["model"])
    assert load_example("ship_model").main(["--rescore", "nope", "--test-report", str(tmp_path / "x.json"),
                                            "--zoo", str(zoo)]) == 2


def test_retrain_commands_name_the_root_each_model_trains_on():
    """tools/train_zoo.sh's roots: the all-scenes model eth-ucy-all, a leave-one-out model without a
    validation part (trained on the train and val files) eth-ucy-tv, the others eth-ucy / nuscenes."""
    import sys

    sys.path.insert(0, str(REPO / "tools"))
    from results_zoo import training_root

    def model(dataset, scene, val_part):
        return ZooModel("m", Path("m.amdw"), dataset, scene, "0", provenance={"val_part": val_part})

    assert training_root(model("eth-ucy", None, None)) == "eth-ucy-all"
    assert training_root(model("eth-ucy", "univ", None)) == "eth-ucy-tv"
    assert training_root(model("eth-ucy", "univ", "univ/val")) == "eth-ucy"
    assert training_root(model("nuscenes", None, "train:holdout")) == "nuscenes"


def _record(packed, tmp_path, option: str, value: str, cfg: PredictConfig) -> Path:
    """Re-record the packed model with `--OPTION VALUE`: refused from its plain report (coverage, no aggregation,
    no speed normalisation), accepted from predictions made with `cfg`; -> the zoo folder."""
    zoo = tmp_path / "zoo"
    shutil.copytree(packed["zoo"], zoo)
    script = load_example("ship_model")
    plain_report = packed["tmp"] / "report" / "report.json"
    assert script.main(["--rescore", NAME, "--test-report", str(plain_report), "--zoo", str(zoo),
                        f"--{option}", value]) == 2
    preds = tmp_path / "amd.parquet"
    run_predict(packed["test"], preds, cfg, get(NAME, zoo).path, quiet=True)
    run_evaluate([preds], packed["test"], tmp_path / "report", EvaluateConfig(figures=False), quiet=True)
    assert script.main(["--rescore", NAME, "--test-report", str(tmp_path / "report" / "report.json"),
                        "--zoo", str(zoo), f"--{option}", value]) == 0
    entry = next(e for e in json.loads((zoo / "index.json").read_text())["models"] if e["name"] == NAME)
    key = option.replace("-", "_")
    assert entry["predict"] == {key: value} == read_shipped(zoo / entry["file"])["predict"]
    return zoo


def test_a_recorded_aggregate_is_what_predict_auto_does(packed, tmp_path):
    """--aggregate on is recorded only from predictions made so, and then `amd predict`'s auto follows it."""
    zoo = _record(packed, tmp_path, "aggregate", "on", PredictConfig(mirror="on", aggregate="on"))
    shipped = get(NAME, zoo).path
    for cfg, expected in ((PredictConfig(mirror="on"), True), (PredictConfig(mirror="on", aggregate="off"), False),
                          (PredictConfig(mirror="off"), False)):
        out = tmp_path / f"{expected}-{cfg.mirror}.parquet"
        run_predict(packed["test"], out, cfg, shipped, quiet=True)
        assert load_predictions(out).meta["aggregate"] is expected, cfg
    check = get(NAME, zoo).metrics["check"]                          # the slice check predicted so as well
    assert rescore(AMDPredictor(shipped), packed["test"], check) == check["scores"]


def test_a_recorded_ranking_is_what_predict_auto_does(packed, tmp_path):
    """--ranking miss is recorded only from predictions ranked so; then `amd predict`'s auto ranks so too."""
    zoo = _record(packed, tmp_path, "ranking", "miss", PredictConfig(ranking="miss"))
    shipped = get(NAME, zoo)
    assert load_predictions(tmp_path / "amd.parquet").meta["miss_cost_m"] == MISS_COST_M
    for cfg, expected in ((PredictConfig(), "miss"), (PredictConfig(ranking="coverage"), "coverage")):
        out = tmp_path / f"{expected}.parquet"
        run_predict(packed["test"], out, cfg, shipped.path, quiet=True)
        assert load_predictions(out).meta["ranking"] == expected, cfg
    check = shipped.metrics["check"]                                 # the slice check ranked so as well
    assert rescore(AMDPredictor(shipped.path), packed["test"], check) == check["scores"]


def test_training_speed_is_shipped_and_recorded_for_older_files(packed, tmp_path):
    """Packing records the training speed from the run's train part; a file without one gets it so
    (tools/ship_model.py --speed-reference), with weights and metrics unchanged."""
    zoo = tmp_path / "zoo"
    shutil.copytree(packed["zoo"], zoo)
    shipped = get(NAME, zoo)
    whole = speed_reference(SampleSet.from_part(packed["data"] / "plaza" / "train", lanes=False)).to_dict()
    assert read_shipped(shipped.path)["speed_reference"] == whole
    assert AMDPredictor(packed["run"] / "best.pt").meta["speed_reference"] is None   # a run's checkpoint: none
    state = read_shipped(shipped.path)
    state["speed_reference"] = None                                  # as packed before amdcli recorded it
    entry = {**json.loads((zoo / "index.json").read_text())["models"][0], "sha256": write_shipped(state, shipped.path)}
    write_index([entry], zoo)
    assert AMDPredictor(shipped.path).meta["speed_reference"] is None
    script = load_example("ship_model")
    assert script.main(["--speed-reference", NAME, str(packed["data"]), "--zoo", str(zoo)]) == 0
    after = get(NAME, zoo)
    assert read_shipped(after.path)["speed_reference"] == whole
    assert after.metrics == shipped.metrics and after.sha256 == file_sha256(after.path)
    assert script.main(["--speed-reference", "nope", str(packed["data"]), "--zoo", str(zoo)]) == 2


@pytest.mark.parametrize("mode", ["on", "fast"])
def test_a_recorded_speed_norm_is_what_predict_auto_does(packed, tmp_path, mode):
    """--speed-norm on / fast is recorded only from predictions made so; then `amd predict`'s auto does the same."""
    zoo = _record(packed, tmp_path, "speed-norm", mode, PredictConfig(speed_norm=mode))
    shipped = get(NAME, zoo)
    for cfg, expected in ((PredictConfig(), mode), (PredictConfig(speed_norm="off"), "off")):
        out = tmp_path / f"{expected}.parquet"
        run_predict(packed["test"], out, cfg, shipped.path, quiet=True)
        assert load_predictions(out).meta["speed_norm"] == expected, cfg
    check = shipped.metrics["check"]
    assert rescore(AMDPredictor(shipped.path), packed["test"], check) == check["scores"]


def _train_zoo_calls(tmp_path, args: list[str], env: dict | None = None) -> list[str]:
    """Run tools/train_zoo.sh with stub `amd` and python that log their arguments and write their --out."""
    calls = tmp_path / "calls.txt"
    stubs = {var: str(write_stub(tmp_path / name, calls, name)) for var, name in (("AMD", "amd"), ("PYTHON", "python"))}
    res = subprocess.run(["bash", "tools/train_zoo.sh", *args], cwd=REPO, capture_output=True, text=True,
                         env={**os.environ, **stubs, **(env or {})}, timeout=60, check=False)
    assert res.returncode == 0, res.stderr
    return calls.read_text().splitlines()


def test_train_zoo_rerecords_a_shipped_model_from_its_own_file(tmp_path):
    """tools/train_zoo.sh ships from best.pt's predictions, then predicts with the shipped (float16) file, with
    the same recorded predict options, and re-records the test metrics from those."""
    out = tmp_path / "out"
    run = out / "runs" / "nuscenes"                      # a finished run and its best.pt predictions: skipped
    run.mkdir(parents=True)
    (run / "best.pt").touch()
    (run / "metrics.csv").write_text("epoch\n" + "".join(f"{e}\n" for e in range(1, 61)))
    (out / "data" / "nuscenes").mkdir(parents=True)
    (out / "data" / "nuscenes" / "manifest.json").touch()
    (out / "data" / "nuscenes.tails").touch()
    calls = _train_zoo_calls(tmp_path, ["-", str(tmp_path), str(out), "nuscenes"], {"NUS_MEMBERS": ""})
    data, preds, reports = out / "data" / "nuscenes", out / "preds", out / "reports"
    assert calls == [
        f"amd predict {data}/val --checkpoint {run}/best.pt --out {preds}/nuscenes.parquet --aggregate on "
        "--ranking miss",
        f"amd evaluate {preds}/nuscenes.parquet --data {data}/val --out {reports}/nuscenes",
        f"python {REPO}/tools/ship_model.py {run} nuscenes --test-report {reports}/nuscenes/report.json "
        "--overwrite --aggregate on --ranking miss",
        f"amd predict {data}/val --checkpoint nuscenes --out {preds}/nuscenes.shipped.parquet --overwrite "
        "--aggregate on --ranking miss",
        f"amd evaluate {preds}/nuscenes.shipped.parquet --data {data}/val --out {reports}/nuscenes.shipped "
        "--overwrite",
        f"python {REPO}/tools/ship_model.py --rescore nuscenes --test-report "
        f"{reports}/nuscenes.shipped/report.json",
    ]


def test_train_zoo_trains_the_nuscenes_ensemble(tmp_path):
    """By default the nuScenes model is the ensemble of the plain run and the two nested runs (NUS_MEMBERS), each
    trained by its recipe."""
    out = tmp_path / "out"
    (out / "data" / "nuscenes").mkdir(parents=True)
    (out / "data" / "nuscenes" / "manifest.json").touch()
    (out / "data" / "nuscenes.tails").touch()
    calls = _train_zoo_calls(tmp_path, ["-", str(tmp_path), str(out), "nuscenes"])
    runs = out / "runs"
    trains = [line for line in calls if line.startswith("amd train")]
    assert [line.split("--out ")[1].split()[0] for line in trains] == [
        f"{runs}/nuscenes", f"{runs}/nuscenes-nest5", f"{runs}/nuscenes-nest15"]
    assert [line.split("--config ")[1].split()[0] for line in trains] == [
        f"{REPO}/tools/recipes/{n}.toml" for n in ("nuscenes", "nuscenes-nest5", "nuscenes-nest15")]
    assert all("--seed 0 " in line and "--epochs 60" in line for line in trains)
    predict = next(line for line in calls if line.startswith("amd predict") and "shipped" not in line)
    assert (f"--checkpoint {runs}/nuscenes/best.pt --checkpoint {runs}/nuscenes-nest5/best.pt --checkpoint "
            f"{runs}/nuscenes-nest15/best.pt" in predict)
    ship = next(line for line in calls if "ship_model.py" in line and "--rescore" not in line)
    assert f"{runs}/nuscenes nuscenes --member {runs}/nuscenes-nest5 --member {runs}/nuscenes-nest15 " in ship


def _recipes(folder: Path, **recipes: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in recipes.items():
        (folder / f"{name.replace('_', '-')}.toml").write_text(text)
    return folder


def test_train_zoo_trains_each_eth_ucy_split_by_its_recipe(tmp_path):
    """Every leave-one-out model trains by tools/recipes/eth-ucy-SCENE.toml, at its epochs, on the train-and-val
    root (their recipes hold no validation part); ETH_PREDICT is what the shipped models predict and record."""
    out = tmp_path / "out"
    for root in ("eth-ucy", "eth-ucy-tv"):
        (out / "data" / root).mkdir(parents=True)
        (out / "data" / root / "manifest.json").touch()
        (out / "data" / f"{root}.tails").touch()
    scenes = ("eth", "hotel", "univ", "zara1", "zara2")
    for scene in scenes:
        (out / "data" / "eth-ucy-tv" / scene / "train").mkdir(parents=True)
    calls = _train_zoo_calls(tmp_path, [str(tmp_path), "-", str(out), *[f"eth-ucy-{s}" for s in scenes]],
                             {"ETH_PREDICT": "--speed-norm fast"})
    trains = {line.split("--config ")[1].split()[0].rsplit("eth-ucy-", 1)[1][:-5]: line
              for line in calls if line.startswith("amd train")}
    epochs = {scene: line.split("--epochs ")[1].split()[0] for scene, line in trains.items()}
    assert epochs == {"eth": "36", "hotel": "36", "univ": "48", "zara1": "24", "zara2": "36"}
    assert all(line.startswith(f"amd train {out}/data/eth-ucy-tv --config") for line in trains.values())
    predicts = [line for line in calls if line.startswith("amd predict")]
    ships = [line for line in calls if "ship_model.py" in line and "--rescore" not in line]
    rescores = [line for line in calls if "ship_model.py --rescore" in line]
    assert len(predicts) == 10 and len(ships) == 5 and len(rescores) == 5
    # a run's best.pt predictions (and the ship made from them) leave --speed-norm out; the shipped file's keep it
    run_predicts = [line for line in predicts if "best.pt" in line]
    assert len(run_predicts) == 5 and not any("--speed-norm" in line for line in run_predicts + ships)
    assert all(line.endswith("--speed-norm fast") for line in rescores)
    assert all(line.endswith("--speed-norm fast") for line in predicts if line not in run_predicts)


def _raw_eth(raw: Path, *scenes: str) -> Path:
    """A raw ETH/UCY folder with one one-row file in each scene's train, val and test folders."""
    for scene in scenes:
        for sub in ("train", "val", "test"):
            (raw / scene / sub).mkdir(parents=True)
            (raw / scene / sub / f"a_{sub}.txt").write_text("0\t1\t0\t0\n")
    return raw


TRAINVAL = 'epochs = 4\n[data]\ntrain_part = "univ/train"\nval_part = "none"\n'


def test_train_zoo_trains_the_trainval_scenes_on_the_val_files_too(tmp_path):
    """A recipe with no validation part trains on raw-tv/<scene>/train (links to the train and val files of the
    other scenes); a recipe with one keeps the plain root and chooses best.pt on <scene>/val."""
    raw = _raw_eth(tmp_path / "raw", "univ", "hotel")
    out = tmp_path / "out"
    (out / "data" / "eth-ucy").mkdir(parents=True)
    (out / "data" / "eth-ucy" / "manifest.json").touch()
    (out / "data" / "eth-ucy.tails").touch()
    recipes = _recipes(tmp_path / "recipes", eth_ucy_univ=TRAINVAL,
                       eth_ucy_hotel='epochs = 4\n[data]\ntrain_part = "hotel/train"\n')
    calls = _train_zoo_calls(tmp_path, [str(raw), "-", str(out), "eth-ucy-univ", "eth-ucy-hotel"],
                             {"RECIPES": str(recipes)})
    assert f"amd preprocess eth-ucy {out}/raw-tv --out {out}/data/eth-ucy-tv --overwrite" in calls
    assert sorted(p.name for p in (out / "raw-tv" / "univ" / "train").iterdir()) == ["a_train.txt", "a_val.txt"]
    assert (out / "raw-tv" / "univ" / "test").resolve() == (raw / "univ" / "test").resolve()
    assert not (out / "raw-tv" / "hotel").exists()
    trains = [line for line in calls if line.startswith("amd train")]
    assert trains[0].startswith(f"amd train {out}/data/eth-ucy --config {recipes}/eth-ucy-hotel.toml")
    assert trains[1].startswith(f"amd train {out}/data/eth-ucy-tv --config {recipes}/eth-ucy-univ.toml")


def test_train_zoo_rebuilds_the_trainval_root_for_a_scene_it_lacks(tmp_path):
    """A train-and-val root built for some scenes is kept for them and rebuilt (all scenes linked) when a wanted
    scene's recipe trains on the val files and the root does not hold that scene yet."""
    raw = _raw_eth(tmp_path / "raw", "univ", "eth")
    out = tmp_path / "out"
    for root in ("eth-ucy", "eth-ucy-tv/univ/train"):
        (out / "data" / root).mkdir(parents=True)
    (out / "data" / "eth-ucy" / "manifest.json").touch()
    for marker in ("eth-ucy.tails", "eth-ucy-tv.tails"):
        (out / "data" / marker).touch()
    recipes = _recipes(tmp_path / "recipes", eth_ucy_univ=TRAINVAL, eth_ucy_eth=TRAINVAL.replace("univ", "eth"))
    env = {"RECIPES": str(recipes)}
    calls = _train_zoo_calls(tmp_path, [str(raw), "-", str(out), "eth-ucy-univ"], env)
    assert not any(line.startswith(("amd preprocess", "amd label-tail")) for line in calls)
    calls = _train_zoo_calls(tmp_path, [str(raw), "-", str(out), "eth-ucy-univ", "eth-ucy-eth"], env)
    assert f"amd preprocess eth-ucy {out}/raw-tv --out {out}/data/eth-ucy-tv --overwrite" in calls
    assert f"amd label-tail {out}/data/eth-ucy-tv" in calls
    assert sorted(p.name for p in (out / "raw-tv" / "eth" / "train").iterdir()) == ["a_train.txt", "a_val.txt"]
    assert (out / "raw-tv" / "univ" / "train").is_dir()


def test_train_zoo_all_scenes_model_trains_by_its_recipe(tmp_path):
    """The all-scenes model (no validation part) trains on its own root by tools/recipes/eth-ucy-all.toml."""
    for raw in ("train", "val"):
        (tmp_path / "raw" / raw).mkdir(parents=True)
    out = tmp_path / "out"
    (out / "data" / "eth-ucy-all").mkdir(parents=True)
    (out / "data" / "eth-ucy-all" / "manifest.json").touch()
    (out / "data" / "eth-ucy-all.tails").touch()
    train = [line for line in _train_zoo_calls(tmp_path, [str(tmp_path), "-", str(out), "eth-ucy-all"])
             if line.startswith("amd train")]
    assert train == [f"amd train {out}/data/eth-ucy-all --config {REPO}/tools/recipes/eth-ucy-all.toml --seed 0 "
                     f"--out {out}/runs/eth-ucy-all --epochs 24 --quiet"]


def test_a_file_shipped_before_sealing_is_resealed_with_nothing_else_changed(packed, tmp_path):
    """tools/ship_model.py --reseal: the file's records get their meta_sha256, so a copy outside the zoo loads;
    weights, records and index entry otherwise unchanged."""
    zoo = tmp_path / "zoo"
    shutil.copytree(packed["zoo"], zoo)
    path = get(NAME, zoo).path
    state = torch.load(path, weights_only=True)
    old = {k: v for k, v in state.items() if k != "meta_sha256"}
    torch.save(old, path)                                            # as shipped before sealing
    entry = {**json.loads((zoo / "index.json").read_text())["models"][0], "sha256": file_sha256(path)}
    write_index([entry], zoo)
    lone = tmp_path / "copy" / path.name
    lone.parent.mkdir()
    shutil.copy(path, lone)
    with pytest.raises(AmdInputError, match="records no metadata checksum"):
        read_shipped(lone)
    assert load_example("ship_model").main(["--reseal", NAME, "--zoo", str(zoo)]) == 0
    shutil.copy(path, lone)
    sealed = read_shipped(lone)
    assert sealed["meta_sha256"] and sealed["weights_sha256"] == old["weights_sha256"]
    assert {k: v for k, v in sealed.items() if k not in ("meta_sha256", "model")} == \
        {k: v for k, v in old.items() if k != "model"}
    assert get(NAME, zoo).sha256 == file_sha256(path)


def test_train_zoo_another_seed_is_scored_and_recorded_not_shipped(tmp_path):
    """ZOO_SEED=1: the recipe trains at seed 1 into runs/NAME-seed1, its test part is predicted and scored, nothing
    is shipped, and ZOO_RECORD keeps the report with what made it."""
    out = tmp_path / "out"
    (out / "data" / "nuscenes").mkdir(parents=True)
    (out / "data" / "nuscenes" / "manifest.json").touch()
    (out / "data" / "nuscenes.tails").touch()
    record = tmp_path / "seeds"
    calls = _train_zoo_calls(tmp_path, ["-", str(tmp_path), str(out), "nuscenes"],
                             {"NUS_MEMBERS": "", "ZOO_SEED": "1", "ZOO_RECORD": str(record), "PYTHON": sys.executable})
    assert [line.split()[:2] for line in calls] == [["amd", "train"], ["amd", "predict"], ["amd", "evaluate"]]
    assert "--seed 1 " in calls[0] and f"--out {out}/runs/nuscenes-seed1 " in calls[0]
    assert f"--checkpoint {out}/runs/nuscenes-seed1/best.pt --out {out}/preds/nuscenes-seed1.parquet" in calls[1]
    schedule = json.loads((record / "nuscenes-seed1" / "schedule.json").read_text())
    assert schedule["recipe"] == "nuscenes" and schedule["seed"] == 1 and schedule["test_part"] == "val"
    assert (record / "nuscenes-seed1" / "report" / "report.json").is_file()
