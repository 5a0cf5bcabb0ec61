"""Benchmark of `amd preprocess`: wall time and peak memory at 1/4, 1/2 and all of the input, plus baselines.

Each measurement runs in a fresh Python process, so its peak RSS is its own (main process and, separately,
the largest worker). One function per data set; `--dataset all` runs every one.

    .venv/bin/python benchmarks/preprocess.py --dataset eth-ucy [--raw ../shared/data/eth_ucy] [--workers 2]

ETH/UCY: the fractions keep the first 1/4, 1/2, all of the annotated frames of every file (same layout, so
every part keeps its files and the work scales with the rows); CPU seconds (process + workers) are reported
next to wall time because the development machine is shared. Measured in the same run: (a) where the time goes,
serially in one process: our parse + windowing, our row building, and the shared writer (schema table +
Parquet), the floor every adapter pays; (b) the baseline, the Social-GAN reference loop (sgan
trajectories.py, transcribed, counting samples only) against our windowing on the same split's files.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"

_RUN = r"""
import json, resource, sys, time
from pathlib import Path
{setup}
def cpu():
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime
t0, c0 = time.perf_counter(), cpu()
{body}
wall, cpu_s = time.perf_counter() - t0, cpu() - c0
me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps(dict(wall_s=wall, cpu_s=cpu_s, peak_mib=me.ru_maxrss / 1024, worker_peak_mib=kids.ru_maxrss / 1024,
                      **extra)))
"""
PREPROCESS = "from amdcli.preprocess.eth_ucy import EthUcyConfig, preprocess_eth_ucy, window_files"


def measure(body: str, setup: str = PREPROCESS) -> dict:
    """Run `body` (which sets `extra`) in a fresh interpreter after `setup` (imports, not timed): wall time,
    CPU time (this process and its workers) and peak RSS."""
    out = subprocess.run([sys.executable, "-c", _RUN.format(setup=setup, body=body)], capture_output=True, text=True,
                         cwd=ROOT)
    if out.returncode:
        raise SystemExit(out.stderr)
    return json.loads(out.stdout.strip().splitlines()[-1])


def truncate_eth_ucy(raw: Path, dst: Path, fraction: float) -> int:
    """Copy the Social-GAN layout keeping the first `fraction` of each file's annotated frames; rows kept."""
    import numpy as np

    rows = 0
    for f in sorted(raw.glob("*/*/*.txt")):
        if f.parts[-3] not in ("eth", "hotel", "univ", "zara1", "zara2"):
            continue
        data = np.loadtxt(f, ndmin=2)
        frames = np.unique(data[:, 0])
        keep = data[data[:, 0] <= frames[max(int(len(frames) * fraction) - 1, 0)]]
        out = dst / f.relative_to(raw)
        out.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(out, keep, fmt=["%d", "%.1f", "%.10g", "%.10g"], delimiter="\t")
        rows += len(keep)
    return rows


def bench_eth_ucy(args) -> list[str]:
    raw = Path(args.raw or SHARED / "eth_ucy")
    lines = [f"eth-ucy ({raw}, workers={args.workers})", "",
             "| input | raw rows | samples | agent rows | wall s | CPU s | CPU s per 100k agent rows | "
             "peak MiB (main) | peak MiB (worker) |", "|---|---|---|---|---|---|---|---|---|"]
    tmp = Path(tempfile.mkdtemp(prefix="bench-pre-"))
    try:
        for frac in (0.25, 0.5, 1.0):
            src = tmp / f"raw{frac}"
            n_raw = truncate_eth_ucy(raw, src, frac)
            r = measure(f"""
c = preprocess_eth_ucy(Path({str(src)!r}), Path({str(tmp / 'out')!r}), EthUcyConfig(workers={args.workers}),
                       overwrite=True, quiet=True)
extra = dict(samples=sum(v['samples'] for v in c.values()), rows=sum(v['agent_rows'] for v in c.values()))
""")
            lines.append(f"| {frac:g} of the frames | {n_raw} | {r['samples']} | {r['rows']} | {r['wall_s']:.2f} | "
                         f"{r['cpu_s']:.2f} | {r['cpu_s'] / r['rows'] * 1e5:.3f} | {r['peak_mib']:.0f} | "
                         f"{r['worker_peak_mib']:.0f} |")
            print(lines[-1], flush=True)
        # where the time goes, one process, serially: windowing, row building, the shared writer's table + Parquet
        b = measure(f"""
_, parts = discover_parts(Path({str(raw)!r}))
t = time.process_time()
w = window_files([p for fs in parts.values() for p in fs], EthUcyConfig(workers=1), quiet=True)
extra = dict(window_s=time.process_time() - t, build_s=0.0, table_s=0.0, parquet_s=0.0)
for name, fs in parts.items():
    t = time.process_time()
    rows = part_rows([(name + '/' + p.stem + '/', p.stem, w[p]) for p in fs if len(w[p].sample_seen)], 8)
    t1 = time.process_time()
    table = agents_table(rows, 0.4)
    t2 = time.process_time()
    write_parquet(table, Path({str(tmp)!r}) / 'w.parquet')
    extra['build_s'] += t1 - t; extra['table_s'] += t2 - t1; extra['parquet_s'] += time.process_time() - t2
    del rows, table
""", setup="from amdcli.atomic import write_parquet\nfrom amdcli.data.schema import agents_table\n"
           "from amdcli.preprocess.eth_ucy import EthUcyConfig, discover_parts, part_rows, window_files")
        total = b["window_s"] + b["build_s"] + b["table_s"] + b["parquet_s"]
        lines += ["", f"Breakdown, one process, serial (CPU seconds; total {total:.2f} s): parse + window the distinct "
                      f"files {b['window_s']:.2f} s ({b['window_s'] / total:.0%}), build rows {b['build_s']:.2f} s "
                      f"({b['build_s'] / total:.0%}), shared writer: agents_table {b['table_s']:.2f} s "
                      f"({b['table_s'] / total:.0%}) + Parquet {b['parquet_s']:.2f} s ({b['parquet_s'] / total:.0%})."]
        # baseline: the Social-GAN reference loop against our windowing, same files, samples only
        split = "zara1"
        ref = measure(f"""
n = sum(social_gan_reference_count(f) for f in sorted(Path({str(raw / split)!r}).glob('*/*.txt')))
extra = dict(samples=n)
""", setup=f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r})\nfrom preprocess import social_gan_reference_count")
        ours = measure(f"""
fs = sorted(Path({str(raw / split)!r}).glob('*/*.txt'))
w = window_files(fs, EthUcyConfig(workers=1), quiet=True)
extra = dict(samples=sum(len(w[p].sample_seen) for p in fs))
""")
        start = measure(PREPROCESS + "\nextra = {}", setup="")                 # the imports themselves
        n_files = len(list((raw / split).glob('*/*.txt')))
        assert ref["samples"] == ours["samples"], (ref, ours)
        lines.append(f"Baseline: the Social-GAN loop (sgan trajectories.py, samples only) on {split}/'s {n_files} files: "
                     f"{ref['cpu_s']:.2f} CPU s; our windowing of the same files (samples and neighbours, 1 process): "
                     f"{ours['cpu_s']:.2f} CPU s = x{ref['cpu_s'] / ours['cpu_s']:.1f} faster "
                     f"(same {ours['samples']} samples; imports not timed).")
        lines.append(f"Timed sections exclude the imports; a bare `amd` process start (interpreter + imports) adds "
                     f"{start['wall_s']:.2f} s of wall time ({start['cpu_s']:.2f} CPU s) outside them.")
        print("\n".join(lines[-4:]))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return lines


def social_gan_reference_count(path: Path, obs_len: int = 8, pred_len: int = 12, min_ped: int = 1) -> int:
    """The sample count of agrimgupta92/sgan TrajectoryDataset for one file, transcribed loop for loop."""
    import math

    import numpy as np

    data = np.loadtxt(path, ndmin=2)
    seq_len = obs_len + pred_len
    frames = np.unique(data[:, 0]).tolist()
    frame_data = [data[frame == data[:, 0], :] for frame in frames]
    num_sequences = int(math.ceil((len(frames) - seq_len + 1) / 1))
    total = 0
    for idx in range(0, num_sequences + 1):
        curr_seq_data = np.concatenate(frame_data[idx:idx + seq_len], axis=0)
        considered = 0
        for ped_id in np.unique(curr_seq_data[:, 1]):
            curr_ped_seq = curr_seq_data[curr_seq_data[:, 1] == ped_id, :]
            pad_front = frames.index(curr_ped_seq[0, 0]) - idx
            pad_end = frames.index(curr_ped_seq[-1, 0]) - idx + 1
            if pad_end - pad_front == seq_len:
                considered += 1
        if considered > min_ped:
            total += considered
    return total


def subset_nuscenes(raw: Path, dst: Path, fraction: float) -> int:
    """Symlink the first `fraction` of the scenes of label/{train,val} (and their maps) into dst; scenes kept."""
    n = 0
    (dst / "map_0.1").mkdir(parents=True)
    for split in ("train", "val"):
        files = sorted((raw / "label" / split).glob("scene-*.txt"))
        (dst / "label" / split).mkdir(parents=True)
        for f in files[:max(1, round(len(files) * fraction))]:
            (dst / "label" / split / f.name).symlink_to(f)
            for m in (f"{f.stem}.png", f"meta_{f.stem}.txt"):
                (dst / "map_0.1" / m).symlink_to(raw / "map_0.1" / m)
            n += 1
    return n


def agentformer_reference_count(raw: Path, radius: float = 50.0, max_neighbors: int = 32) -> tuple[int, int]:
    """The same samples as a per-row Python loop (the style of AgentFormer's nuScenes loader): for every flagged
    non-ego row, look up the 17 (frame, agent) steps of the target and of its neighbours within `radius` at the
    current frame (nearest first, capped) in a dict. No lanes, no output. Returns (samples, agent rows)."""
    import math

    samples = rows_out = 0
    for f in sorted(raw.glob("label/*/scene-*.txt")):
        rows = [line.split() for line in f.read_text().splitlines() if line.strip()]
        pos = {(int(float(r[0])), int(float(r[1]))): (float(r[13]), float(r[15])) for r in rows}
        by_frame: dict[int, list[int]] = {}
        for fr, ag in pos:
            by_frame.setdefault(fr, []).append(ag)
        for r in rows:
            if r[17] == "1.0" and r[1] != "99.0":
                fr, ag = int(float(r[0])), int(float(r[1]))
                x, y = pos[(fr, ag)]
                near = sorted((math.hypot(pos[(fr, o)][0] - x, pos[(fr, o)][1] - y), o) for o in by_frame[fr] if o != ag)
                group = [ag] + [o for d, o in near if d <= radius][:max_neighbors]
                _ = [[pos.get((fr + k, o)) for k in range(-4, 13)] for o in group]
                samples += 1
                rows_out += len(group)
    return samples, rows_out


NUSCENES = "from amdcli.preprocess.nuscenes import NuScenesConfig, preprocess_nuscenes"


def bench_nuscenes(args) -> list[str]:
    """1/4, 1/2, all of the 613 scenes (with lanes) and all without lanes; then, serially in one process, where
    the time goes, and the baseline: a per-row Python loop against our reader + sample building."""
    raw = Path(args.raw or SHARED / "nuscenes_pred_agentformer")
    lines = [f"nuscenes ({raw}, AgentFormer layout, workers={args.workers})", "",
             "| input | scenes | samples | agent rows | lane rows | wall s | CPU s | CPU s per 100 scenes | "
             "peak MiB (main) | peak MiB (worker) |", "|---|---|---|---|---|---|---|---|---|---|"]
    tmp = Path(tempfile.mkdtemp(prefix="bench-nus-"))
    run = """
c = preprocess_nuscenes(Path({src!r}), Path({out!r}), NuScenesConfig(workers={w}, lanes={lanes}), overwrite=True,
                        quiet=True)
extra = dict(samples=sum(v['samples'] for v in c.values()), rows=sum(v['agent_rows'] for v in c.values()),
             lanes=sum(v.get('lane_rows', 0) for v in c.values()))
"""
    try:
        for frac, lanes in ((0.25, True), (0.5, True), (1.0, True), (1.0, False)):
            src = tmp / f"raw{frac}"
            n = subset_nuscenes(raw, src, frac) if not src.exists() else len(list(src.glob("label/*/*.txt")))
            r = measure(run.format(src=str(src), out=str(tmp / "out"), w=args.workers, lanes=lanes), NUSCENES)
            what = f"{frac:g} of the scenes" + ("" if lanes else ", agents only (lanes=false)")
            lines.append(f"| {what} | {n} | {r['samples']} | {r['rows']} | {r['lanes']} | {r['wall_s']:.2f} | "
                         f"{r['cpu_s']:.2f} | {r['cpu_s'] / n * 100:.2f} | {r['peak_mib']:.0f} | "
                         f"{r['worker_peak_mib']:.0f} |")
            print(lines[-1], flush=True)
        stages = measure(f"""
files = sorted(Path({str(tmp / 'raw1.0')!r}).glob('label/*/scene-*.txt'))
cfg, maps, t = NuScenesConfig(), Path({str(tmp / 'raw1.0')!r}) / 'map_0.1', {{}}
def timed(name, fn):
    t0 = time.process_time(); out = fn(); t[name] = t.get(name, 0.0) + time.process_time() - t0; return out
chunks = [files[i:i + 16] for i in range(0, len(files), 16)]
labels = [timed('parse', lambda c=c: read_label_files(c)) for c in chunks]
rows = [timed('windows', lambda c=c, l=l: scene_samples(label_tracks(l, [p.stem for p in c]), cfg))
        for c, l in zip(chunks, labels)]
agents = concat_agents(rows)
lanes = []
for f in files:
    pool = timed('raster', lambda: raster_lane_pool(read_raster_map(maps / f'{{f.stem}}.png', maps / f'meta_{{f.stem}}.txt'), cfg))
    m = np.flatnonzero(agents.is_target & (agents.scene_id == f.stem))
    lanes.append(timed('lanes', lambda: select_lanes(pool, agents.sample_id[m], agents.origin[m], cfg.lane_radius_m, cfg.max_lanes)))
lanes = concat_lanes(lanes)
timed('write', lambda: (write_parquet(agents_table(agents, 0.5), Path({str(tmp)!r}) / 'a.parquet'),
                        write_parquet(lanes_table(lanes), Path({str(tmp)!r}) / 'l.parquet')))
extra = dict(t, samples=int(agents.is_target.sum()))
""", "import numpy as np\nfrom amdcli.atomic import write_parquet\nfrom amdcli.data.schema import agents_table, lanes_table\n"
     "from amdcli.preprocess.lane_segments import concat_lanes, select_lanes\n"
     "from amdcli.preprocess.nuscenes import NuScenesConfig, concat_agents, scene_samples\n"
     "from amdcli.preprocess.nuscenes_agentformer import label_tracks, read_label_files\n"
     "from amdcli.preprocess.raster_lanes import raster_lane_pool, read_raster_map")
        total = sum(stages[k] for k in ("parse", "windows", "raster", "lanes", "write"))
        lines += ["", f"Serially, one process, all {n} scenes, CPU s ({total:.2f} s): " + ", ".join(
            f"{label} {stages[k]:.2f} s ({stages[k] / total:.0%})" for k, label in
            (("parse", "label parsing"), ("windows", "windows + neighbours"), ("raster", "raster -> lane segments"),
             ("lanes", "lanes per sample"), ("write", "tables + Parquet")))]
        ref = measure(f"""
samples, rows = agentformer_reference_count(Path({str(tmp / 'raw1.0')!r}))
extra = dict(samples=samples, rows=rows)
""", f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r})\nfrom preprocess import agentformer_reference_count")
        assert (ref["samples"], ref["rows"]) == (r["samples"], r["rows"]), (ref, r)
        ours = stages["parse"] + stages["windows"]
        lines.append(f"- Baseline, a per-row Python loop in the style of AgentFormer's loader (dict lookups of the 17 "
                     f"steps of the target and of its neighbours; no checks, no lanes, no output) on all {n} scenes: "
                     f"{ref['cpu_s']:.2f} CPU s; our checked reader + windows + neighbours on the same files: {ours:.2f} CPU s "
                     f"(x{ref['cpu_s'] / ours:.1f} faster); same {r['samples']} samples and {r['rows']} agent rows")
        print("\n".join(lines[-2:]))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return lines


DATASETS = {"eth-ucy": bench_eth_ucy, "nuscenes": bench_nuscenes}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", choices=[*DATASETS, "all"], default="all")
    ap.add_argument("--raw", help="raw input folder (default ../shared/data/<data set>)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    for name, fn in DATASETS.items():
        if args.dataset in (name, "all"):
            fn(args)


if __name__ == "__main__":
    main()
