"""tools/lib.sh check_run_settings: tools/ablations_nuscenes.sh never takes a run folder trained with other
settings for the one asked (a finished full run was once recorded as three Table 8 cells)."""

import subprocess
from pathlib import Path

LIB = Path(__file__).resolve().parents[1] / "tools" / "lib.sh"


def _check(run: Path, *pairs: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", f'source "{LIB}"; set +e; check_run_settings "$@"; echo "rc=$?"', "-",
                           str(run), *pairs], capture_output=True, text=True)


def _run(tmp_path: Path, sidecar: str | None = None) -> Path:
    run = tmp_path / "seed0" / "full"
    run.mkdir(parents=True)
    (run / "config.toml").write_text('seed = 0\nepochs = 40\n\n[optim]\nlr = 0.002\n\n[loss]\nlambda2 = 0.1\n')
    if sidecar is not None:
        (tmp_path / "seed0" / "full.settings").write_text(sidecar)
    return run


def test_the_same_settings_pass_in_any_spelling(tmp_path):
    done = _check(_run(tmp_path), "epochs=40", "seed=0", "optim.lr=2e-3", "loss.lambda2=0.1")
    assert done.stdout.strip() == "rc=0" and not done.stderr


def test_another_value_schedule_or_unset_key_is_refused_naming_the_folder(tmp_path):
    run = _run(tmp_path)
    for pairs, why in ((("loss.lambda2=0.5",), "loss.lambda2 is 0.1, not 0.5"),
                       (("epochs=12",), "epochs is 40, not 12"),
                       (("contrastive.m_early=0.9",), "contrastive.m_early is 'unset', not 0.9")):
        done = _check(run, *pairs)
        assert done.stdout.strip() == "rc=2", pairs
        assert done.stderr.strip() == f"error: {run}: trained with other settings ({why}); give another OUT"


def test_a_setting_the_run_had_but_was_not_asked_is_refused(tmp_path):
    run = _run(tmp_path, sidecar="optim.lr=2e-3\nloss.lambda2=0.1\n")
    assert _check(run, "epochs=40", "optim.lr=2e-3", "loss.lambda2=0.1").stdout.strip() == "rc=0"
    done = _check(run, "epochs=40", "optim.lr=2e-3")
    assert done.stdout.strip() == "rc=2" and "it was also trained with loss.lambda2=0.1" in done.stderr


def test_train_run_refuses_a_run_trained_with_other_arguments(tmp_path):
    """tools/lib.sh train_run (ETH/UCY ablations, the zoo): RUN.args names what the run was trained with; the same
    arguments at any schedule go on (a longer one continues it), others stop with exit 2 before `amd train`."""
    run = tmp_path / "full"
    run.mkdir()
    (tmp_path / "full.args").write_text("data --ablation full --epochs 12\n")
    script = (f'source "{LIB}"; set +e; AMD=false; epochs_done() {{ echo 12; }}; touch "{run}/best.pt"; '
              f'( train_run x "{run}" 12 "$@" ); echo "rc=$?"')
    same = subprocess.run(["bash", "-c", script, "-", "data", "--ablation", "full"], capture_output=True, text=True)
    assert same.stdout.strip() == "rc=0" and "skipped" in same.stderr
    other = subprocess.run(["bash", "-c", script, "-", "data", "--ablation", "noDCL"], capture_output=True, text=True)
    assert other.stdout.strip() == "rc=2"
    assert f"error: {run}: trained with other arguments (data --ablation full --epochs 12)" in other.stderr


def test_table8_lane_without_cells_prints_its_usage_and_exits_2():
    lane = LIB.parent / "table8_lane.sh"
    done = subprocess.run(["bash", str(lane)], capture_output=True, text=True)
    assert done.returncode == 2
    assert "tools/table8_lane.sh TAG:KEY=VALUE" in done.stderr and "is skipped" in done.stderr
