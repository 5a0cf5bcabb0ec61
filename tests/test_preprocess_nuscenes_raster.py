"""AgentFormer raster map -> lane polylines: thinning, chain tracing, pool, file checks, and the real rasters."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from amdcli.errors import AmdInputError
from amdcli.preprocess.nuscenes import NuScenesConfig
from amdcli.preprocess.raster_lanes import RasterMap, boundary, pixel_chains, raster_lane_pool, read_raster_map, thin


def test_thin_makes_a_thick_line_one_pixel_wide():
    img = np.zeros((20, 40), bool)
    img[8:11, 3:37] = True                                   # a 3-px-thick horizontal bar
    line = thin(img)
    cols = line.sum(0)
    assert cols[6:34].tolist() == [1] * 28                   # one pixel per column along the bar
    assert line[8:11].sum() == line.sum()                    # inside the bar


def test_boundary_ignores_the_image_border():
    img = np.zeros((10, 10), bool)
    img[:, :5] = True                                         # touches three image edges
    b = boundary(img)
    assert b[:, 4].all() and b.sum() == 10
    rng = np.random.default_rng(0)                            # = scipy's erosion with a border of ones
    for _ in range(10):
        m = rng.random((30, 20)) < 0.6
        assert (boundary(m) == (m & ~ndimage.binary_erosion(m, border_value=1))).all()


def test_pixel_chains_order_a_line_and_split_a_tee():
    img = np.zeros((12, 12), bool)
    img[5, 1:11] = True
    rc, chain = pixel_chains(img)
    assert (chain == 0).all()
    assert np.abs(np.diff(rc[:, 1])).tolist() == [1] * 9     # consecutive pixels, one end to the other
    img[6:11, 5] = True                                       # a stem down from (5, 5): a T junction
    rc, chain = pixel_chains(img)
    assert len(np.unique(chain)) == 2
    for c in np.unique(chain):                                # each chain is 8-connected in order
        steps = np.abs(np.diff(rc[chain == c], axis=0)).max(1)
        assert (steps == 1).all()
    branch = rc[chain == 1] if len(rc[chain == 1]) < len(rc[chain == 0]) else rc[chain == 0]
    assert tuple(branch[0]) in {(5, 5), (5, 4), (5, 6)} or tuple(branch[-1]) in {(5, 5), (5, 4), (5, 6)}


def test_pool_of_a_synthetic_raster():
    layers = np.zeros((3, 150, 90), bool)                    # 50 m x 30 m at 3 px/m
    layers[0, 30:120, 15:75] = True                          # drivable block
    layers[2, 45:105, 44:46] = True                          # lane divider along x at y ~ 15 m
    raster = RasterMap(layers, x_min=100.0, y_min=200.0, scale=3.0)
    pool = raster_lane_pool(raster, NuScenesConfig(nodes_per_lane=5, lane_spacing_m=2.0))
    div = pool.lane_type == "lane_divider"
    pts = pool.node_xy[div][pool.node_mask[div]]
    assert np.allclose(pts[:, 1], 200.0 + 45.5 / 3, atol=0.4)            # on the divider
    assert pts[:, 0].min() == pytest.approx(115.0, abs=0.5) and pts[:, 0].max() == pytest.approx(135.0, abs=0.5)
    gaps = np.diff(np.unique(pts[:, 0]))
    assert np.allclose(gaps, gaps[0]) and gaps[0] == pytest.approx(2.0, abs=0.1)
    bnd = pool.node_xy[pool.lane_type == "drivable_boundary"][pool.node_mask[pool.lane_type == "drivable_boundary"]]
    # boundary nodes lie on the block's outline: x in {110, 140} or y in {205, 225} (within a pixel)
    on_x = np.minimum(np.abs(bnd[:, 0] - 110.2), np.abs(bnd[:, 0] - 139.8)) < 0.5
    on_y = np.minimum(np.abs(bnd[:, 1] - 205.2), np.abs(bnd[:, 1] - 224.8)) < 0.5
    assert (on_x | on_y).all()
    assert (pool.lane_type == "road_divider").sum() == 0
    chained = {tuple(p) for p in pool.pairs.tolist()}
    segs = np.flatnonzero(div)
    assert all((a, b) in chained for a, b in zip(segs[:-1], segs[1:]))  # consecutive divider segments adjacent


def write_raster(tmp_path, layers_cv2_order: np.ndarray, meta="630.0\n1404.0\n3.0\n"):
    png, txt = tmp_path / "scene-0001.png", tmp_path / "meta_scene-0001.txt"
    rgb = np.moveaxis(layers_cv2_order, 0, -1)[..., ::-1].astype(np.uint8) * 255   # on disk as cv2 writes BGR
    Image.fromarray(rgb).save(png)
    txt.write_text(meta)
    return png, txt


def test_read_raster_map_reverses_to_cv2_channel_order(tmp_path):
    layers = np.zeros((3, 6, 4), bool)
    layers[0, 0, 0] = layers[1, 1, 1] = layers[2, 2, 2] = True
    raster = read_raster_map(*write_raster(tmp_path, layers))
    assert (raster.layers == layers).all()
    assert (raster.x_min, raster.y_min, raster.scale) == (630.0, 1404.0, 3.0)


@pytest.mark.parametrize("meta, message", [("1\n2\n", "expected three"), ("1\n2\nx\n", "expected three numbers"),
                                           ("1\n2\n0\n", r"scale \(> 0\)")])
def test_bad_meta_files(tmp_path, meta, message):
    png, txt = write_raster(tmp_path, np.zeros((3, 4, 4), bool), meta)
    with pytest.raises(AmdInputError, match=message):
        read_raster_map(png, txt)


def test_missing_or_broken_png(tmp_path):
    png, txt = write_raster(tmp_path, np.zeros((3, 4, 4), bool))
    png.write_bytes(b"not a png")
    with pytest.raises(AmdInputError, match="not a readable PNG"):
        read_raster_map(png, txt)
    with pytest.raises(AmdInputError, match="map file not found"):
        read_raster_map(tmp_path / "scene-0002.png", txt)


def test_real_raster_agrees_with_real_trajectories(nuscenes_pred_raw):
    """On real scenes, vehicles stand on the drivable layer (so the x=row / y=column layout is right) and
    divider nodes lie on divider pixels."""
    for scene in ("scene-0301", "scene-0003"):
        split = "train" if scene == "scene-0301" else "val"
        raster = read_raster_map(nuscenes_pred_raw / "map_0.1" / f"{scene}.png",
                                 nuscenes_pred_raw / "map_0.1" / f"meta_{scene}.txt")
        xy = np.loadtxt(nuscenes_pred_raw / "label" / split / f"{scene}.txt", usecols=(13, 15))
        rc = np.floor((xy - [raster.x_min, raster.y_min]) * raster.scale).astype(int)
        assert raster.layers[0][rc[:, 0], rc[:, 1]].mean() > 0.95
        swapped = np.clip(rc[:, ::-1], 0, np.array(raster.layers.shape[1:]) - 1)
        assert raster.layers[0][swapped[:, 0], swapped[:, 1]].mean() < 0.9
        pool = raster_lane_pool(raster, NuScenesConfig())
        for k, name in ((1, "road_divider"), (2, "lane_divider")):
            sel = pool.lane_type == name
            pts = pool.node_xy[sel][pool.node_mask[sel]]
            prc = np.floor((pts - [raster.x_min, raster.y_min]) * raster.scale).astype(int)
            near = np.zeros(len(prc), bool)
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    r = np.clip(prc[:, 0] + dr, 0, raster.layers.shape[1] - 1)
                    c = np.clip(prc[:, 1] + dc, 0, raster.layers.shape[2] - 1)
                    near |= raster.layers[k][r, c]
            assert len(pts) > 20 and near.mean() > 0.97, (scene, name, near.mean())
