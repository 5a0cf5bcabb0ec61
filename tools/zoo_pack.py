"""Pack a finished `amd train` run into the zoo: strip its checkpoint to weights only, record the data
contract, provenance and the test metrics of `amd evaluate`, write NAME.amdw and update index.json.

    ship_run(Path("runs/zara1"), "eth-ucy-zara1", Path("reports/zara1/report.json"))
"""

from __future__ import annotations

import json
import re
import subprocess
from datetime import datetime, timezone
from pathlib import Path

from amdcli import __version__
from amdcli.data.manifest import AGENTS, LANES, find_root, read_manifest
from amdcli.errors import AmdInputError
from amdcli.artifact.checkpoint import BEST, LAST
from amdcli.zoo.check import CHECK_SAMPLES, check_record
from amdcli.artifact.index import ETH_UCY_SCENES, read_index, write_index, zoo_dir
from amdcli.artifact.shipped_file import (SHIPPED_SUFFIX, read_model_state, read_shipped, run_states,
                                         shipped_recipe, shipped_state, stored_weights, weights_sha256,
                                         write_shipped)

BASELINES = ("cv", "kalman")
NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9._-]*$")
REPO = Path(__file__).resolve().parents[2]
# the `amd predict` settings a shipped model may record (what its auto options follow)
PREDICT_KEYS = {"aggregate": ("on", "off"), "ranking": ("coverage", "miss"), "speed_norm": ("on", "fast", "off")}


def git_commit(repo: Path = REPO) -> str:
    """HEAD of the checkout (+ "-dirty" with uncommitted changes), or "unknown" outside a git checkout."""
    try:
        head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"{head}-dirty" if dirty else head


def _report_model(report: dict, path: Path, model: str | None) -> tuple[str, list[dict]]:
    """The AMD model of the report (its one non-baseline model, or `model`) and its inputs."""
    names = list(dict.fromkeys(i["model"] for i in report["inputs"] if i["model"] not in BASELINES))
    if model is None:
        if len(names) != 1:
            raise AmdInputError(path, f"holds {len(names)} AMD models ({', '.join(names) or 'none'}); "
                                      "choose one with --report-model")
        model = names[0]
    inputs = [i for i in report["inputs"] if i["model"] == model]
    if not inputs:
        raise AmdInputError(path, f"has no predictions of model {model!r} (models: {', '.join(names)})")
    return model, inputs


def _checkpoint_file(run_dir: Path, inputs: list[dict], report_path: Path) -> Path:
    """The run's checkpoint the test predictions were made with (best.pt, else last.pt, when not recorded)."""
    used = {Path(i.get("meta", {}).get("checkpoint") or "").name for i in inputs} - {""}
    if len(used) > 1:
        raise AmdInputError(report_path, f"its predictions come from several checkpoints ({', '.join(sorted(used))})")
    name = used.pop() if used else (BEST if (run_dir / BEST).is_file() else LAST)
    if name not in (BEST, LAST) or not (run_dir / name).is_file():
        raise AmdInputError(report_path, f"its predictions come from {name!r}, which is not a checkpoint of {run_dir}")
    return run_dir / name


def _is_shipped(source: Path) -> bool:
    return Path(source).suffix == SHIPPED_SUFFIX


def _source(source: Path | str) -> Path:
    """A run folder as given, or a shipped model (its name or .amdw file) -> its .amdw file."""
    from amdcli.artifact.index import resolve_checkpoint

    path = resolve_checkpoint(source)
    return path if _is_shipped(path) else Path(source)


def _member_files(sources: list[Path], inputs: list[dict], report_path: Path) -> list[Path]:
    """The checkpoints of an ensemble's runs (or shipped models), in order, as its test predictions recorded
    them (`members`)."""
    recorded = {tuple(i.get("meta", {}).get("members") or ()) for i in inputs}
    if len(recorded) != 1 or len(next(iter(recorded))) != len(sources):
        raise AmdInputError(report_path, f"its predictions are not of one ensemble of these {len(sources)} runs "
                                         "(predict with one --checkpoint per run, in the same order)")
    files = [Path(p) for p in next(iter(recorded))]
    for source, file in zip(sources, files):
        if _is_shipped(source):
            ok = file.resolve() == source.resolve()
        else:
            ok = file.name in (BEST, LAST) and file.resolve() == (source / file.name).resolve()
        if not ok:
            raise AmdInputError(report_path, f"its ensemble member {file} is not a checkpoint of {source}")
    return files


def _test_dir(inputs: list[dict], test_data: Path | None, report_path: Path) -> Path:
    if test_data is not None:
        path = Path(test_data)
    else:
        source = Path(inputs[0].get("meta", {}).get("source") or "")
        path = source.parent if source.name == AGENTS else source
    if not (path / AGENTS).is_file():
        raise AmdInputError(report_path, f"cannot find the test part of its predictions ({path}); "
                                         "give it with --test-data PART_DIR")
    return path


def _scene(dataset: str, train_part: str, scene: str | None) -> str | None:
    if scene is not None:
        return None if scene in ("", "none") else scene
    head = (train_part or "").split("/")[0]
    return head if dataset == "eth-ucy" and head in ETH_UCY_SCENES else None


def contract_for(state: dict, test_dir: Path, scene: str | None) -> dict:
    """What data the model expects: shape and limits, the data set, and how it was preprocessed."""
    manifest = read_manifest(find_root(test_dir))
    data = state["config"].get("data", {})
    dataset = str(manifest.get("dataset", ""))
    return {"dataset": dataset, "scene": _scene(dataset, state.get("train_part"), scene),
            "history_steps": int(state["history_steps"]), "future_steps": int(state["future_steps"]),
            "dt_s": float(state["dt_s"]), "max_neighbors": int(data.get("max_neighbors", -1)),
            "max_lanes": int(data.get("max_lanes", -1)), "lanes": (test_dir / LANES).is_file(),
            "num_modes": int(state["config"].get("model", {}).get("num_modes", 0)),
            "preprocess": {"layout": manifest.get("source", {}).get("layout"), "params": manifest.get("params", {}),
                           "raw": Path(manifest.get("source", {}).get("path", "")).name,
                           "schema_version": manifest.get("schema_version")}}


def config_overrides(config: dict) -> list[str]:
    """The run's config keys that differ from this amdcli's TrainConfig defaults, as `--set key=value` values."""
    from amdcli.config import to_dict
    from amdcli.train.config import TrainConfig

    def flat(d: dict, prefix: str = "") -> dict:
        out = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    default, run = flat(to_dict(TrainConfig())), flat(config)
    skip = {"data.train_part", "data.val_part", "seed", "epochs", "ablation"}   # options of their own
    return [f"{k}={json.dumps(v)}" for k, v in run.items() if k not in skip and default.get(k, object()) != v]


def check_predict(predict: dict | None) -> dict:
    """The `amd predict` choices to record with a shipped model (validated on its run's validation part)."""
    predict = dict(predict or {})
    for key, value in predict.items():
        if value not in PREDICT_KEYS.get(key, ()):
            raise AmdInputError(None, f"cannot record predict setting {key}={value!r} with a shipped model "
                                      f"(recordable: {', '.join(f'{k}={v}' for k, vs in PREDICT_KEYS.items() for v in vs)})")
    return predict


def with_speed_reference(state: dict, data_root: Path, predict: dict) -> dict:
    """`state` with its training speed (predict/speed_norm.py), computed from its train part under `data_root`
    where that is there and it has none yet; a model to record speed_norm on or fast needs it."""
    if state.get("speed_reference"):
        return state
    from amdcli.data.samples import SampleSet
    from amdcli.predict.speed_norm import speed_reference

    train_dir = Path(data_root) / str(state.get("train_part") or "")
    if not (train_dir / AGENTS).is_file():
        if predict.get("speed_norm", "off") != "off":
            raise AmdInputError(train_dir, "no agents.parquet: the model's train part sets its speed reference")
        return state
    try:
        return {**state, "speed_reference": speed_reference(SampleSet.from_part(train_dir, lanes=False)).to_dict()}
    except ValueError:                                   # too few moving targets to have a speed
        return state


def _made_with(value) -> str:
    """A predictions file's on / off (/ fast) setting: a string, or a bool as aggregate (and older files'
    speed_norm) record it."""
    return value if isinstance(value, str) else ("on" if value else "off")


def _check_made_as(inputs: list[dict], predict: dict, report_path: Path) -> None:
    """Refuse a report whose predictions were not made with the aggregation, ranking and speed normalisation
    the model is to record."""
    for key in ("aggregate", "speed_norm"):                        # on / off (/ fast) settings
        should = predict.get(key, "off")
        made = {_made_with(i.get("meta", {}).get(key, False)) for i in inputs}
        if made != {should}:
            raise AmdInputError(report_path, f"its predictions were made with {key} {', '.join(sorted(made))}, but "
                                             f"the model is to record {key} {should}: predict again with "
                                             f"--{key.replace('_', '-')} {should}")
    ranking = predict.get("ranking")
    made = {i.get("meta", {}).get("ranking", "coverage") for i in inputs}
    if ranking is not None and made != {ranking}:
        raise AmdInputError(report_path, f"its predictions were ranked by {', '.join(sorted(made))}, but the model "
                                         f"is to record ranking {ranking}: predict again with --ranking {ranking}")


def _check_as_shipped(path: Path | list[Path], weights: list[dict], predict: dict, test_dir: Path, part: str,
                      n: int, speed: dict | None = None) -> dict:
    """The slice check, predicted as the shipped file will: its (float16) weights (one state dict per ensemble
    member), its recorded predict settings and training speed."""
    from amdcli.predict.predictors import AMDPredictor

    predictor = AMDPredictor(path)
    nets = getattr(predictor.model, "members", [predictor.model])
    for net, state in zip(nets, weights, strict=True):
        net.load_state_dict(state)
    predictor.meta["predict"] = dict(predict)
    speed = speed or predictor.recipe.speed_reference
    predictor.meta["recipe"] = shipped_recipe({**predictor.meta, "predict": predict, "speed_reference": speed,
                                               "members": [{"config": c} for c in predictor.configs[1:]]})
    return check_record(predictor, test_dir, part, n)


def provenance_for(state: dict, run_dir: Path, ckpt: Path, commit: str | None) -> dict:
    """Code commit, data parts, schedule and seed of the run (relative names only, no machine paths)."""
    cfg = state["config"]
    data, optim = cfg.get("data", {}), cfg.get("optim", {})
    recorded = run_dir / "run.json"                       # written by `amd train` where it records its commit
    if commit is None and recorded.is_file():
        commit = json.loads(recorded.read_text()).get("commit")
    return {"commit": commit or git_commit(), "amdcli_version": __version__,
            "packed_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "run": run_dir.name, "checkpoint": ckpt.name, "train_part": state.get("train_part"),
            "val_part": state.get("val_part"), "limit_train": data.get("limit_train", 0),
            "limit_val": data.get("limit_val", 0), "ablation": state.get("ablation"), "seed": cfg.get("seed"),
            "schedule": {"epochs": int(state.get("epoch") or 0), "planned_epochs": cfg.get("epochs"),
                         "batch_size": cfg.get("batch_size"), "steps": int(state.get("step") or 0),
                         "max_steps": cfg.get("max_steps"), "lr": optim.get("lr"),
                         "warmup_steps": optim.get("warmup_steps")},
            "best_val_score": state.get("best_score"), "config_overrides": config_overrides(cfg)}


def metrics_for(report: dict, model: str, inputs: list[dict]) -> dict:
    """The report's records of `model` (every part, horizon, k and subset), without the model column."""
    records = [{k: v for k, v in r.items() if k != "model"} for r in report["records"] if r["model"] == model]
    return {"parts": list(dict.fromkeys(i["part"] for i in inputs)),
            "samples": {i["part"]: int(i["samples"]) for i in inputs},
            "evaluate": {k: report.get("config", {}).get(k) for k in ("ks", "miss_threshold_m", "horizons_s",
                                                                     "table1_horizon_s")},
            "records": records}


def _read_report(test_report: Path, report_model: str | None) -> tuple[dict, str, list[dict]]:
    """report.json of `amd evaluate` on a model's test predictions -> (report, the model's name, its inputs)."""
    if not test_report.is_file():
        raise AmdInputError(test_report, "no such report (run `amd evaluate` on the model's test predictions)")
    report = json.loads(test_report.read_text())
    return (report, *_report_model(report, test_report, report_model))


def ship_run(run_dir: Path, name: str, test_report: Path, *, zoo: Path | None = None, test_data: Path | None = None,
             scene: str | None = None, report_model: str | None = None, commit: str | list[str] | None = None,
             check_samples: int = CHECK_SAMPLES, overwrite: bool = False, predict: dict | None = None,
             members: list[Path] | tuple = ()) -> dict:
    """Write zoo/NAME.amdw from RUN_DIR's checkpoint and the report.json of its test predictions; returns
    the index entry. `predict` records the `amd predict` settings its auto follows (e.g. {"aggregate": "on"});
    the test predictions must have been made so. With `members` (more run folders) the file ships the
    ensemble of RUN_DIR and them, whose test predictions the report holds (`amd predict --checkpoint` once per
    run, in this order; `commit`: one for all runs or one per run). An ensemble's RUN_DIR or member may also be
    a shipped model (its name or .amdw file), joined with its shipped float16 weights, config and
    provenance (its recorded commit stands), so that a shipped model grows into an ensemble without its run
    folder, which does not outlive its machine; a shipped ensemble so joins with each of its runs. The file is
    read back through the zoo (weights_only, checksum) before this returns."""
    run_dir, test_report, folder = Path(run_dir), Path(test_report), zoo_dir(zoo)
    predict = check_predict(predict)
    if not NAME_PATTERN.match(name):
        raise AmdInputError(None, f"model name {name!r}: use lower-case letters, digits, '.', '_' and '-'")
    entries = read_index(folder)
    if any(e["name"] == name for e in entries) and not overwrite:
        raise AmdInputError(folder, f"already ships a model named {name!r} (pass --overwrite to replace it)")
    report, model, inputs = _read_report(test_report, report_model)
    run_dirs = [_source(d) for d in (run_dir, *members)]
    if members:
        ckpts = _member_files(run_dirs, inputs, test_report)
    elif _is_shipped(run_dirs[0]):
        raise AmdInputError(run_dirs[0], "a shipped model joins another only as an ensemble member "
                                         "(give --member RUN_DIR; to re-record its metrics, --rescore it)")
    else:
        ckpts = [_checkpoint_file(run_dir, inputs, test_report)]
    commits = list(commit) if isinstance(commit, (list, tuple)) else [commit] * len(run_dirs)
    if len(commits) != len(run_dirs):
        raise AmdInputError(None, f"{len(commits)} commits for {len(run_dirs)} runs: give one, or one per run")
    # (state, source, checkpoint, commit) of every run; a shipped ensemble among them joins with each of its runs
    runs = [(state, d, c, k) for d, c, k in zip(run_dirs, ckpts, commits) for state in run_states(read_model_state(c))]
    states = [state for state, *_ in runs]
    test_dir = _test_dir(inputs, test_data, test_report)
    states = [with_speed_reference(s, find_root(test_dir), predict) for s in states]
    contract = contract_for(states[0], test_dir, scene)
    for state, _, ckpt, _ in runs[1:]:
        if contract_for(state, test_dir, scene) != contract:
            raise AmdInputError(ckpt, f"its data contract differs from the first ensemble member's ({ckpts[0]})")
    _check_made_as(inputs, predict, test_report)
    metrics = metrics_for(report, model, inputs)
    weights = [stored_weights(s["model"]) for s in states]
    metrics["check"] = _check_as_shipped(ckpts if members else ckpts[0], weights, predict, test_dir,
                                         inputs[0]["part"], check_samples, states[0].get("speed_reference"))
    provenance = [dict(s["provenance"]) if _is_shipped(c) else provenance_for(s, d, c, k)   # a shipped one's stands
                  for s, d, c, k in runs]
    if len(states) > 1:
        provenance[0]["members"] = provenance[1:]            # the other runs of the ensemble, in order
    shipped = shipped_state(states[0], name, contract, provenance[0], metrics, predict,
                            [s["config"] for s in states[1:]], weights[1:])
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}{SHIPPED_SUFFIX}"
    sha = write_shipped(shipped, path)
    entry = {"name": name, "file": path.name, "sha256": sha, "bytes": path.stat().st_size,
             "dataset": contract["dataset"], "scene": contract["scene"], "contract": contract,
             "provenance": shipped["provenance"], "metrics": metrics, "predict": predict}
    write_index([e for e in entries if e["name"] != name] + [entry], folder)
    read_shipped(path)                                  # through the index: checksum and contract
    return entry


def _rewrite_shipped(name: str, zoo: Path | None, change) -> dict:
    """Rewrite NAME.amdw as `change(state)` gives it (sealed again) and its index entry's checksum; the entry."""
    folder = zoo_dir(zoo)
    entries = read_index(folder)
    entry = next((e for e in entries if e["name"] == name), None)
    if entry is None:
        raise AmdInputError(folder, f"ships no model named {name!r}")
    path = folder / entry["file"]
    sha = write_shipped(change(read_shipped(path)), path)
    entry = {**entry, "sha256": sha, "bytes": path.stat().st_size}
    write_index([entry if e["name"] == name else e for e in entries], folder)
    read_shipped(path)
    return entry


def record_speed_reference(name: str, data_root: Path, *, zoo: Path | None = None) -> dict:
    """Record a shipped model's training speed (predict/speed_norm.py), computed from its train part under
    `data_root`, in NAME.amdw and its index entry; weights, metrics and predict settings stay as shipped (with
    speed_norm off, predictions do not change). For models packed before amdcli recorded it; returns the entry."""
    return _rewrite_shipped(name, zoo, lambda state: with_speed_reference({**state, "speed_reference": None},
                                                                           data_root, {"speed_norm": "on"}))


def reseal_shipped(name: str, *, zoo: Path | None = None) -> dict:
    """Rewrite NAME.amdw as it is, sealing its records (meta_sha256, shipped_file.py), and its index entry's
    checksum: for files shipped before amdcli sealed them. Returns the entry."""
    return _rewrite_shipped(name, zoo, lambda state: state)


def rescore_shipped(name: str, test_report: Path, *, zoo: Path | None = None, test_data: Path | None = None,
                    report_model: str | None = None, check_samples: int = CHECK_SAMPLES,
                    predict: dict | None = None) -> dict:
    """Re-record a shipped model's test metrics and slice check from a new `amd evaluate` report of its
    predictions (after a change to how predictions are ranked or scored, or with the recorded `amd predict`
    settings updated by `predict`, key by key); weights (float16 from now on, if shipped before), contract and
    provenance stay as shipped. Rewrites NAME.amdw and its index entry; returns the entry."""
    folder, test_report = zoo_dir(zoo), Path(test_report)
    entries = read_index(folder)
    entry = next((e for e in entries if e["name"] == name), None)
    if entry is None:
        raise AmdInputError(folder, f"ships no model named {name!r}")
    report, model, inputs = _read_report(test_report, report_model)
    path = folder / entry["file"]
    state = read_shipped(path)
    state["predict"] = check_predict({**(state.get("predict") or {}), **(predict or {})})
    test_dir = _test_dir(inputs, test_data, test_report)
    state = with_speed_reference(state, find_root(test_dir), state["predict"])
    state["model"] = stored_weights(state["model"])       # a file shipped before float16 storage is halved here
    state["weights_sha256"] = weights_sha256(state["model"])
    members = state.get("members") or []
    for member in members:
        member["model"] = stored_weights(member["model"])
        member["weights_sha256"] = weights_sha256(member["model"])
    _check_made_as(inputs, state["predict"], test_report)
    metrics = metrics_for(report, model, inputs)
    metrics["check"] = _check_as_shipped(path, [state["model"]] + [m["model"] for m in members], state["predict"],
                                         test_dir, inputs[0]["part"], check_samples, state.get("speed_reference"))
    state["metrics"] = metrics
    sha = write_shipped(state, path)
    entry = {**entry, "sha256": sha, "bytes": path.stat().st_size, "metrics": metrics, "predict": state["predict"]}
    write_index([entry if e["name"] == name else e for e in entries], folder)
    read_shipped(path)
    return entry
