"""Benchmark `amd predict` and `amd evaluate` on synthetic nuScenes-sized data (2 cores, CPU).

Prints: per-scene latency at batch size 1 (median, p95) and throughput at a large batch, for the AMD model
(default ModelConfig, K = 10; modes ranked by probability, by coverage as `amd predict` does by default, and
by coverage of the pooled modes of each scene and its mirror image, `--mirror on`, and with those 2K modes
merged into K by k-means, `--aggregate on`; and an ensemble of 3 such models, aggregated likewise, ranked by
coverage and for misses, `--ranking miss`)
and the constant-velocity baseline in the same run; then evaluate over
9,041 samples x 10 modes, against nuscenes-devkit's metric functions looped per sample as the baseline.

    .venv/bin/python benchmarks/predict.py [--threads 2] [--scenes 200]
    .venv/bin/python benchmarks/predict.py --real-only --data data/nuscenes/val --checkpoint runs/nus/best.pt
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from amdcli.baselines import constant_velocity
from amdcli.data.frames import to_global
from amdcli.data.samples import SampleSet
from amdcli.data.synthetic import write_synthetic_root
from amdcli.model.amd import AMDModel
from amdcli.model.config import ModelConfig
from amdcli.model.ensemble import ModelEnsemble
from amdcli.predict.mode_ranking import coverage_ranking, miss_ranking
from amdcli.predict.predictors import forecast_batch


def _amd_step(model, samples, idx, ranking="probability", mirror=False, aggregate=False):
    prob, loc, _, _ = forecast_batch(model, samples.batch(idx), ranking, mirror, aggregate)
    xy = to_global(loc.numpy(), samples.arrays["origin"][idx][:, None, None],
                   samples.arrays["rotation"][idx][:, None, None])
    return prob, xy


def _cv_step(samples, idx):
    a = samples.arrays
    fut = constant_velocity(a["target_hist"][idx].astype(np.float64), a["target_hist_mask"][idx], samples.future_steps)
    return to_global(fut, a["origin"][idx][:, None], a["rotation"][idx][:, None])


def _latency(fn, n):
    times = []
    for i in range(n):
        t0 = time.perf_counter()
        fn(np.array([i]))
        times.append(time.perf_counter() - t0)
    return np.median(times) * 1e3, np.percentile(times, 95) * 1e3


def _throughput(fn, total, batch):
    t0 = time.perf_counter()
    for start in range(0, total, batch):
        fn(np.arange(start, min(start + batch, total)))
    return total / (time.perf_counter() - t0)


def _ranking_ms(batch: int, repeats: int = 5) -> tuple[float, float]:
    """Median ms of coverage_ranking and miss_ranking on a batch of random modes [batch, 10, 12, 2]."""
    g = torch.Generator().manual_seed(0)
    loc = torch.randn(batch, 10, 12, 2, generator=g, dtype=torch.float64).cumsum(2)
    scale = torch.rand(batch, 10, 12, 2, generator=g, dtype=torch.float64) + 0.1
    prob = torch.softmax(torch.randn(batch, 10, generator=g, dtype=torch.float64), -1)
    out = []
    for fn in (lambda: coverage_ranking(prob, loc), lambda: miss_ranking(prob, loc, scale)):
        fn()
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        out.append(float(np.median(times)) * 1e3)
    return out[0], out[1]


def bench_predict(tmp: Path, scenes: int, batch: int) -> None:
    root = write_synthetic_root(tmp / "data", {"val": max(scenes, batch * 2)}, lanes=True, history_steps=5,
                                future_steps=12, dt_s=0.5, n_neighbors=8)
    samples = SampleSet.from_part(root / "val")
    model = AMDModel(ModelConfig(num_modes=10), samples.history_steps, samples.future_steps).eval()
    ensemble = ModelEnsemble([model] + [AMDModel(ModelConfig(num_modes=10), samples.history_steps,
                                                 samples.future_steps) for _ in range(2)]).eval()
    n_params = sum(p.numel() for p in model.parameters())
    print(f"predict: {scenes} scenes at batch 1, {len(samples)} at batch {batch}; 8 neighbours, 4 lanes x 10 "
          f"nodes, K=10, {n_params:,} parameters")
    threads = torch.get_num_threads()
    for t in sorted({1, threads}):
        torch.set_num_threads(t)
        with torch.inference_mode():
            _amd_step(model, samples, np.arange(8))                                # warm-up
            amd_med, amd_p95 = _latency(lambda i: _amd_step(model, samples, i), scenes)
            amd_tp = _throughput(lambda i: _amd_step(model, samples, i), len(samples), batch)
            cov_med, _ = _latency(lambda i: _amd_step(model, samples, i, "coverage"), scenes)
            cov_tp = _throughput(lambda i: _amd_step(model, samples, i, "coverage"), len(samples), batch)
            mir_med, _ = _latency(lambda i: _amd_step(model, samples, i, "coverage", True), scenes)
            mir_tp = _throughput(lambda i: _amd_step(model, samples, i, "coverage", True), len(samples), batch)
            agg_med, _ = _latency(lambda i: _amd_step(model, samples, i, "coverage", True, True), scenes)
            agg_tp = _throughput(lambda i: _amd_step(model, samples, i, "coverage", True, True), len(samples), batch)
            ens_med, _ = _latency(lambda i: _amd_step(ensemble, samples, i, "coverage", True, True), scenes)
            ens_tp = _throughput(lambda i: _amd_step(ensemble, samples, i, "coverage", True, True), len(samples),
                                 batch)
            miss_med, _ = _latency(lambda i: _amd_step(ensemble, samples, i, "miss", True, True), scenes)
            miss_tp = _throughput(lambda i: _amd_step(ensemble, samples, i, "miss", True, True), len(samples),
                                  batch)
        cv_med, cv_p95 = _latency(lambda i: _cv_step(samples, i), scenes)
        cv_tp = _throughput(lambda i: _cv_step(samples, i), len(samples), batch)
        print(f" torch threads {t}:")
        print(f"  AMD  latency median {amd_med:.2f} ms  p95 {amd_p95:.2f} ms   throughput {amd_tp:,.0f} scenes/s")
        print(f"  CV   latency median {cv_med:.3f} ms  p95 {cv_p95:.3f} ms   throughput {cv_tp:,.0f} scenes/s")
        print(f"  ratio AMD/CV latency {amd_med / cv_med:.0f}x, CV/AMD throughput {cv_tp / amd_tp:.0f}x")
        print(f"  AMD ranked by coverage (amd predict's default): latency median {cov_med:.2f} ms, throughput "
              f"{cov_tp:,.0f} scenes/s ({amd_tp / cov_tp:.2f}x the time of ranking by probability)")
        print(f"  AMD mirrored + coverage (--mirror on): latency median {mir_med:.2f} ms, throughput "
              f"{mir_tp:,.0f} scenes/s ({cov_tp / mir_tp:.2f}x the time of coverage alone)")
        print(f"  AMD mirrored, aggregated + coverage (--aggregate on): latency median {agg_med:.2f} ms, throughput "
              f"{agg_tp:,.0f} scenes/s ({mir_tp / agg_tp:.2f}x the time of mirrored + coverage)")
        print(f"  ensemble of 3, mirrored, aggregated + coverage: latency median {ens_med:.2f} ms, throughput "
              f"{ens_tp:,.0f} scenes/s ({agg_tp / ens_tp:.2f}x the time of one model so)")
        print(f"  ensemble of 3, aggregated, ranked for misses (--ranking miss): latency median {miss_med:.2f} ms, "
              f"throughput {miss_tp:,.0f} scenes/s ({ens_tp / miss_tp:.2f}x the time of the coverage ranking)")
        cov_ms, miss_ms = _ranking_ms(batch)
        print(f"  the ranking alone, a batch of {batch} x K=10 random modes: coverage {cov_ms:.1f} ms, "
              f"miss {miss_ms:.1f} ms")
    torch.set_num_threads(threads)


def bench_evaluate(tmp: Path, n: int = 9041, k: int = 10) -> None:
    from nuscenes.eval.prediction import metrics as dk

    from amdcli.atomic import write_parquet
    from amdcli.data.frames import to_local
    from amdcli.evaluate.ground_truth import load_ground_truth
    from amdcli.evaluate.run import EvaluateConfig, run_evaluate
    from amdcli.evaluate.scores import SampleScores, aggregate, score_samples
    from amdcli.predict.predictions_io import predictions_table

    root = write_synthetic_root(tmp / "eval", {"val": n}, history_steps=5, future_steps=12, dt_s=0.5, n_neighbors=1)
    gt = load_ground_truth("val", root / "val")
    rng = np.random.default_rng(0)
    xy = gt.fut[:, None] + rng.normal(0, 1.5, (n, k, 12, 2)).cumsum(2) * 0.3      # [S, K, T, 2]
    prob = rng.dirichlet(np.ones(k), n)
    samples = SampleSet.from_part(root / "val")
    local = to_local(xy, samples.arrays["origin"][:, None, None], samples.arrays["rotation"][:, None, None])
    write_parquet(predictions_table(gt.sample_id, prob, xy, local, np.ones_like(xy), model="noise", dt_s=0.5),
                  tmp / "p.parquet")
    order = np.argsort(-prob, 1)
    sorted_xy = np.take_along_axis(xy, order[..., None, None], 1)
    t0 = time.perf_counter()
    metrics = score_samples(sorted_xy, gt.fut, gt.fut_mask, {6.0: 12}, (1, 5, 10), 2.0)
    core6 = time.perf_counter() - t0
    t0 = time.perf_counter()
    metrics = score_samples(sorted_xy, gt.fut, gt.fut_mask, {2.0: 4, 4.0: 8, 6.0: 12}, (1, 5, 10), 2.0)
    aggregate(SampleScores("m", "val", k, gt.sample_id, metrics, {"all": np.ones(n, bool)}, {}))
    core = time.perf_counter() - t0
    cfg = EvaluateConfig(figures=False, horizons_s=[2.0, 4.0, 6.0])
    t0 = time.perf_counter()
    run_evaluate([tmp / "p.parquet"], root / "val", tmp / "rep", cfg, quiet=True)
    full = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_evaluate([tmp / "p.parquet"], root / "val", tmp / "rep2", EvaluateConfig(horizons_s=[2.0, 4.0, 6.0]),
                 quiet=True)
    with_fig = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(n):                       # devkit baseline: its functions, one sample at a time, 6 s only
        g = dk.stack_ground_truth(gt.fut[i], k)
        dk.min_ade_k(xy[i], g, prob[i]), dk.min_fde_k(xy[i], g, prob[i]), dk.miss_rate_top_k(xy[i], g, prob[i], 2.0)
    devkit = time.perf_counter() - t0
    print(f"evaluate: {n} samples x {k} modes x 12 steps")
    print(f"  metrics at 6 s, k in (1, 5, 10): {core6 * 1e3:.0f} ms; nuscenes-devkit functions looped per sample "
          f"(6 s, every k): {devkit * 1e3:.0f} ms ({devkit / core6:.0f}x slower)")
    print(f"  metrics + subset means at 2/4/6 s, k in (1, 5, 10): {core * 1e3:.0f} ms")
    print(f"  run_evaluate end to end (read files, score, tables, report): {full:.2f} s; with figures {with_fig:.2f} s")


def bench_real(tmp: Path, part: Path, checkpoint: Path | None) -> None:
    """`run_predict` (AMD if a checkpoint is given, and CV) and `run_evaluate` on a real preprocessed part."""
    from amdcli.evaluate.run import EvaluateConfig, run_evaluate
    from amdcli.predict.run import PredictConfig, run_predict

    preds = []
    for model in (["amd"] if checkpoint else []) + ["cv"]:
        t0 = time.perf_counter()
        info = run_predict(part, tmp / f"{model}.parquet", PredictConfig(model=model),
                           checkpoint if model == "amd" else None, quiet=True)
        dt = time.perf_counter() - t0
        preds.append(tmp / f"{model}.parquet")
        print(f"real {part}: predict {model}: {info['samples']} samples x {info['modes']} modes in {dt:.2f} s "
              f"({info['samples'] / dt:,.0f} samples/s, load + predict + write)")
    if checkpoint:
        from amdcli.predict.predictors import AMDPredictor

        amd = AMDPredictor(checkpoint)
        samples = SampleSet.from_part(part)
        n = min(200, len(samples))
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        with torch.inference_mode():
            amd_med, amd_p95 = _latency(lambda i: _amd_step(amd.model, samples, i), n)
        torch.set_num_threads(threads)
        print(f"real {part}: AMD latency at batch 1, 1 thread, first {n} samples "
              f"({samples.arrays['nbr_mask'].shape[1]} neighbour / {samples.arrays['lane_mask'].shape[1]} lane slots): "
              f"median {amd_med:.2f} ms, p95 {amd_p95:.2f} ms")
    for figures in (False, True):
        t0 = time.perf_counter()
        run_evaluate(preds, part, tmp / f"rep-{figures}", EvaluateConfig(figures=figures), quiet=True)
        print(f"real {part}: evaluate {' + '.join(p.stem for p in preds)}{' with figures' if figures else ''}: "
              f"{time.perf_counter() - t0:.2f} s")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--batch", type=int, default=512)
    ap.add_argument("--data", type=Path, help="also time predict/evaluate on this real preprocessed part")
    ap.add_argument("--checkpoint", type=Path, help="AMD checkpoint for --data (else CV only)")
    ap.add_argument("--real-only", action="store_true", help="only the --data measurements")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        if not args.real_only:
            bench_predict(Path(tmp), args.scenes, args.batch)
            bench_evaluate(Path(tmp))
        if args.data is not None:
            bench_real(Path(tmp), args.data, args.checkpoint)


if __name__ == "__main__":
    main()
