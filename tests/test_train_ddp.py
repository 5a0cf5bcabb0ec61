"""`amd train` under torchrun with two processes (gloo on CPU), no code change: both ranks end with
identical weights, rank 0 alone writes the run folder, and the MoCo queue is the same on every rank."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from amdcli.artifact.checkpoint import read_checkpoint
from amdcli.train.loop import weights_hash
from test_train_fixtures import TINY, deaf_to_ctrl_c, make_eth_slice


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.real_data
def _torchrun_train(root, out, cwd):
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nnodes", "1", "--nproc-per-node", "2",
           "--master-addr", "127.0.0.1", "--master-port", str(_free_port()),
           "-m", "amdcli.cli", "train", str(root), "--out", str(out), "--quiet", "--epochs", "2",
           *[a for kv in TINY + ["model.dropout=0.1", "checkpoint_every=3", "contrastive.diag_every=2"]
             for a in ("--set", kv)]]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env, cwd=cwd)


@pytest.mark.real_data
def test_two_processes_agree_on_the_weights(tmp_path):
    root = make_eth_slice(tmp_path)
    out = tmp_path / "run"
    proc = _torchrun_train(root, out, tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    state = read_checkpoint(out / "last.pt")
    # 160 samples over 2 ranks of 32 per step: 2 steps per epoch, each step sees 64 samples
    assert state["step"] == 4 and state["rank_rng"]["world_size"] == 2
    hashes = state["rank_weights"]
    assert len(hashes) == 2 and hashes[0] == hashes[1]
    from amdcli.model.amd import AMDModel
    from amdcli.artifact.checkpoint import model_config_from

    model = AMDModel(model_config_from(state, out / "last.pt"), 8, 12)
    model.load_state_dict(state["model"])
    assert weights_hash(model) == hashes[0]
    # every step enqueued both ranks' keys: 4 steps x 64 keys fill the 64-slot queue with real indices
    assert (state["moco"]["queue_index"] >= 0).all()
    # the per-rank RNG streams differ (different augmentations on the two shards)
    assert not (state["rank_rng"]["generator"][0] == state["rank_rng"]["generator"][1]).all()
    from amdcli.train.metrics_log import read_metrics

    assert all(r["grad_ratio"] > 0 for r in read_metrics(out / "metrics.csv"))   # the diagnostics under DDP
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(
        ["config.toml", "recipe.toml", "metrics.csv", "last.pt", "best.pt", "pseudo_labels.parquet", "loss_curve.png",
         "run.json"])


@pytest.mark.real_data
def test_plain_amd_train_starts_its_own_workers_and_matches_torchrun(tmp_path):
    """`amd train --set processes=2` without torchrun (train/launch.py): the same run, bit for bit, as
    torchrun's two processes."""
    root = make_eth_slice(tmp_path)
    proc = _torchrun_train(root, tmp_path / "torchrun", tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp_path / "own"
    cmd = [sys.executable, "-m", "amdcli.cli", "train", str(root), "--out", str(out), "--quiet", "--epochs", "2",
           *[a for kv in TINY + ["model.dropout=0.1", "checkpoint_every=3", "contrastive.diag_every=2", "processes=2"]
             for a in ("--set", kv)]]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ours, ref = read_checkpoint(out / "last.pt"), read_checkpoint(tmp_path / "torchrun" / "last.pt")
    assert ours["rank_rng"]["world_size"] == 2 and ours["step"] == ref["step"] == 4
    assert ours["rank_weights"] == ref["rank_weights"]


def test_a_failing_worker_is_one_line_and_exit_2(tmp_path):
    """A bad input seen by the workers: rank 0 reports it once, the parent exits 2, nothing is left."""
    from typer.testing import CliRunner

    from amdcli.cli import app

    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["train", str(tmp_path / "missing"), "--out", str(out), "--set", "processes=2"])
    assert res.exit_code == 2 and not out.exists()


def test_auto_processes_rules():
    from amdcli.train.launch import MIN_STEPS, auto_processes, usable_cores

    assert auto_processes(3, 10, 64, "cpu") == 3                       # asked for
    assert auto_processes(0, 10, 64, "cpu", saved=2) == 2             # a resumed run keeps its world size
    assert auto_processes(0, 10 ** 6, 64, "cuda:0") == 1              # one process on a GPU
    assert auto_processes(0, MIN_STEPS * 64 * 2 - 1, 64, "cpu") == 1  # too few steps for two
    assert auto_processes(0, 10 ** 6, 64, "cpu") == min(usable_cores(), 8)


@pytest.mark.real_data
def test_two_worker_processes_resume_exactly(tmp_path):
    """Under the default of one worker per core (here 2): one epoch, then --resume to two, ends with the
    weights of two epochs straight (constant lr and momentum, so the schedule does not depend on the length)."""
    root = make_eth_slice(tmp_path)
    flat = TINY + ["model.dropout=0.1", "processes=2", "optim.warmup_steps=0", "optim.min_lr_ratio=1.0",
                   "contrastive.m_early=0.99", "contrastive.m_mid=0.99", "contrastive.m_late=0.99"]
    args = [a for kv in flat for a in ("--set", kv)]

    def train(out, epochs, *extra):
        cmd = [sys.executable, "-m", "amdcli.cli", "train", str(root), "--out", str(out), "--quiet",
               "--epochs", str(epochs), *args, *extra]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-3000:]

    train(tmp_path / "straight", 2)
    train(tmp_path / "resumed", 1)
    train(tmp_path / "resumed", 2, "--resume")
    a, b = read_checkpoint(tmp_path / "straight" / "last.pt"), read_checkpoint(tmp_path / "resumed" / "last.pt")
    assert a["rank_rng"]["world_size"] == b["rank_rng"]["world_size"] == 2
    assert a["step"] == b["step"] == 4 and a["rank_weights"] == b["rank_weights"]


def _workers(parent: int) -> list[int]:
    """The spawned training workers (not multiprocessing's resource tracker) of process `parent`, from /proc."""
    found = []
    for d in Path("/proc").iterdir():
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) if d.name.isdigit() else None
            cmdline = (d / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == parent and b"spawn_main" in cmdline and b"resource_tracker" not in cmdline:
            found.append(int(d.name))
    return found


def _running(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _hear_ctrl_c() -> None:
    """In the child, before exec: SIGINT and SIGQUIT back to their defaults, as a terminal's foreground job has
    them (a suite started as a background job of a script inherits both ignored, and so would its `amd train`)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGQUIT, signal.SIG_DFL)


def _states(pids: list[int]) -> str:
    """Each process's state, the kernel function it sleeps in and its blocked / ignored / caught signal masks
    (/proc status SigBlk, SigIgn, SigCgt: SIGINT is bit 0x2), for a failure message."""
    out = []
    for pid in pids:
        d = Path("/proc") / str(pid)
        try:
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
            masks = [ln.split()[1].lstrip("0") or "0" for ln in (d / "status").read_text().splitlines()
                     if ln.startswith(("SigBlk", "SigIgn", "SigCgt"))]
            out.append(f"{pid}:{state}:{(d / 'wchan').read_text() or '-'}:blk/ign/cgt={'/'.join(masks)}")
        except OSError:
            out.append(f"{pid}:gone")
    return " ".join(out)


@pytest.mark.real_data
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL, signal.SIGINT], ids=["sigterm", "sigkill", "ctrl-c"])
def test_stopping_amd_train_stops_its_workers(tmp_path, sig):
    """A killed `amd train` leaves no worker training on (and writing the run folder): SIGTERM stops them and
    exits 143 with a line saying to resume; after SIGKILL the workers get their parent-death signal; Ctrl-C (SIGINT
    to the whole process group) stops every process, exit 130."""
    root = make_eth_slice(tmp_path)
    cmd = [sys.executable, "-m", "amdcli.cli", "train", str(root), "--out", str(tmp_path / "run"), "--quiet",
           "--epochs", "500", *[a for kv in TINY + ["processes=2"] for a in ("--set", kv)]]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            start_new_session=True,                  # its own process group, as a terminal's job
                            preexec_fn=_hear_ctrl_c)
    deadline, workers = time.time() + 120, []
    while len(workers) < 2 and time.time() < deadline and proc.poll() is None:
        workers = _workers(proc.pid)
        time.sleep(0.2)
    assert len(workers) == 2, proc.stderr.read() if proc.poll() is not None else "no workers"
    time.sleep(2)
    try:
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail(f"amd train still running 60 s after {sig.name}: {_states([proc.pid, *workers])}")
        if sig == signal.SIGTERM:
            assert proc.returncode == 143 and "continue with: amd train " in err and " --resume" in err, err[-2000:]
        if sig == signal.SIGINT:
            assert proc.returncode == 130, err[-2000:]
        deadline = time.time() + 30
        while any(_running(w) for w in workers) and time.time() < deadline:
            time.sleep(0.2)
        assert not any(_running(w) for w in workers), _states(workers)
    finally:                                    # whatever failed, nothing of this test trains on after it
        with contextlib.suppress(OSError):
            os.killpg(proc.pid, signal.SIGKILL)              # its own process group: the workers are in it
        proc.wait()


def test_workers_that_miss_ctrl_c_are_stopped_after_the_grace():
    """After Ctrl-C the workers get CTRL_C_GRACE_S in all to end on their own; one that does not is terminated."""
    import multiprocessing as mp

    from amdcli.train.launch import stop_workers

    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=deaf_to_ctrl_c) for _ in range(2)]
    for p in procs:
        p.start()
    t0 = time.monotonic()
    stop_workers(procs, grace_s=1.0)
    assert time.monotonic() - t0 < 5.0
    assert all(p.exitcode == -signal.SIGTERM for p in procs)
