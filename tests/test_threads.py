"""amdcli/threads.py: the default torch threads are the cores free now; an explicit count or OMP_NUM_THREADS wins."""

import torch

import amdcli.threads as threads


def test_free_cores_counts_the_idle_share(monkeypatch):
    times = iter([(1000.0, 500.0), (1200.0, 600.0)])                  # half the time idle over the look
    monkeypatch.setattr(threads, "_cpu_times", lambda: next(times))
    monkeypatch.setattr(threads.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(threads.os, "sched_getaffinity", lambda pid: {0, 1})
    assert threads.free_cores(0.0) == 1
    times = iter([(1000.0, 500.0), (1200.0, 700.0)])                  # all idle
    assert threads.free_cores(0.0) == 2
    times = iter([(1000.0, 500.0), (1200.0, 500.0)])                  # all busy: still one thread
    assert threads.free_cores(0.0) == 1
    monkeypatch.setattr(threads, "_cpu_times", lambda: None)          # no /proc/stat: every core
    assert threads.free_cores(0.0) == 2


def test_explicit_threads_and_omp_num_threads_win(monkeypatch):
    before = torch.get_num_threads()
    try:
        monkeypatch.setenv("OMP_NUM_THREADS", "1")
        assert threads.set_threads(0) == 1 and torch.get_num_threads() == 1
        assert threads.set_threads(2) == 2
        monkeypatch.delenv("OMP_NUM_THREADS")
        monkeypatch.setattr(threads, "free_cores", lambda: 1)
        assert threads.set_threads(0) == 1
    finally:
        torch.set_num_threads(before)
