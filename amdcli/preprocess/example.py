"""A small synthetic pedestrian data set in the Social-GAN leave-one-out layout, for the demo and tests.

`write_example(raw_dir)` writes RAW_DIR/<split>/{train,val,test}/*.txt (tab-separated `frame ped x y`,
frame step 10 = 2.5 Hz, metres) that `amd preprocess eth-ucy` reads like the real ETH/UCY folders.
Three scenes are simulated; each of the two splits holds one scene out as its test set and splits the
other two in time (first 75 % of frames train, the rest val), as Social-GAN's splits do.

The motion is varied so that later stages find tails: people walk alone or in groups of 2-3 side by
side, and each walker may turn (up to 90 degrees over a few seconds), stop and go on, speed up or slow
down, or stand still; they enter at random times and leave when they are done, so neighbours come and go.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FRAME_STEP = 10
DT_S = 0.4
SCENES = {"plaza": 0, "corridor": 1, "crossing": 2}     # scene -> seed offset
SPLITS = {"plaza": ("corridor", "crossing"), "corridor": ("plaza", "crossing")}  # held-out -> train/val scenes
N_FRAMES = 120                                          # annotated frames per scene (48 s)
N_GROUPS = 14                                           # walking groups per scene


def _walk(rng: np.random.Generator, n: int, steps: int) -> np.ndarray:
    """[n, steps, 2] leader paths: a heading and a speed per step, changed by random manoeuvres."""
    speed0 = rng.uniform(0.8, 1.6, n)                                   # [n] m/s preferred
    heading = rng.uniform(-np.pi, np.pi, n)
    start = rng.uniform(-8.0, 8.0, (n, 2)) - 7.0 * np.stack([np.cos(heading), np.sin(heading)], -1)
    standing = rng.random(n) < 0.08
    target = np.where(standing, 0.0, speed0)
    speed = target.copy()
    turn_left = np.zeros(n, int)                                         # steps of turning left to do
    yaw_rate = np.zeros(n)
    stop_left = np.zeros(n, int)
    pos = np.empty((n, steps, 2))
    pos[:, 0] = start
    for t in range(1, steps):                                            # a few hundred steps; vectorised over walkers
        new_turn = (turn_left == 0) & (rng.random(n) < 0.03) & ~standing
        yaw_rate = np.where(new_turn, rng.choice([-1, 1], n) * rng.uniform(0.25, 0.6, n), yaw_rate)
        turn_left = np.where(new_turn, rng.integers(4, 10, n), np.maximum(turn_left - 1, 0))
        heading = heading + np.where(turn_left > 0, yaw_rate * DT_S, 0.0)
        new_stop = (stop_left == 0) & (rng.random(n) < 0.015) & ~standing
        stop_left = np.where(new_stop, rng.integers(4, 15, n), np.maximum(stop_left - 1, 0))
        change = (rng.random(n) < 0.02) & ~standing
        target = np.where(change, rng.uniform(0.4, 2.4, n), target)
        want = np.where(stop_left > 0, 0.0, target)
        speed = speed + 0.5 * (want - speed)                              # ~1 s to reach the new speed
        step = np.stack([np.cos(heading), np.sin(heading)], -1) * (speed * DT_S)[:, None]
        pos[:, t] = pos[:, t - 1] + step + rng.normal(0.0, 0.015, (n, 2))
    return pos


def simulate_scene(seed: int, n_frames: int = N_FRAMES, n_groups: int = N_GROUPS) -> np.ndarray:
    """[R, 4] rows (frame, ped, x, y) of one scene, sorted by frame then ped."""
    rng = np.random.default_rng(seed)
    life = rng.integers(24, 80, n_groups)                                # frames each group stays
    enter = rng.integers(0, n_frames - 20, n_groups)
    leader = _walk(rng, n_groups, int(life.max()))                       # [G, T, 2]
    size = rng.choice([1, 1, 2, 2, 3], n_groups)
    rows = []
    ped = 0
    for slot in range(3):                                                # member slot within a group
        g = np.flatnonzero(size > slot)
        d = np.diff(leader[g], axis=1, prepend=leader[g][:, :1])
        d[:, 0] = d[:, 1]
        normal = np.stack([-d[..., 1], d[..., 0]], -1) / np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-6)[..., None]
        side = (0.0, 0.7, -0.7)[slot]
        xy = leader[g] + side * normal + rng.normal(0.0, 0.02, leader[g].shape)   # side by side
        k = np.arange(leader.shape[1])
        alive = (k < life[g, None]) & (enter[g, None] + k < n_frames)   # [g, T]
        gi, ki = np.nonzero(alive)
        ids = ped + np.arange(len(g))
        ped += len(g)
        rows.append(np.column_stack([(enter[g][gi] + ki) * FRAME_STEP, ids[gi] + 1, xy[gi, ki]]))
    data = np.concatenate(rows)
    return data[np.lexsort((data[:, 1], data[:, 0]))]


def _save(rows: np.ndarray, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, rows, fmt=["%d", "%.1f", "%.4f", "%.4f"], delimiter="\t")


def write_example(raw_dir: Path, seed: int = 0) -> Path:
    """Write the example raw data set under `raw_dir` (created) and return it."""
    raw_dir = Path(raw_dir)
    scenes = {name: simulate_scene(seed * 100 + k) for name, k in SCENES.items()}
    for held_out, others in SPLITS.items():
        _save(scenes[held_out], raw_dir / held_out / "test" / f"{held_out}.txt")
        for name in others:
            rows = scenes[name]
            cut = np.unique(rows[:, 0])[int(0.75 * len(np.unique(rows[:, 0])))]
            _save(rows[rows[:, 0] < cut], raw_dir / held_out / "train" / f"{name}_train.txt")
            _save(rows[rows[:, 0] >= cut], raw_dir / held_out / "val" / f"{name}_val.txt")
    return raw_dir
