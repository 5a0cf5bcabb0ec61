"""Kalman difficulty (ADE/FDE against the future, FDE at the last valid step) and minFDE of predictions."""

from __future__ import annotations

import numpy as np
import pytest

from amdcli.tails.config import KalmanConfig
from amdcli.tails.prediction_error import kalman_errors, predictions_min_fde


def _line(n: int, start: float = 0.0, step: float = 1.0) -> np.ndarray:
    return np.stack([start + step * np.arange(n), np.zeros(n)], -1)


def test_straight_track_has_zero_error():
    hist, fut = _line(8)[None], _line(12, 8.0)[None]
    ade, fde = kalman_errors(hist, np.ones((1, 8), bool), fut, np.ones((1, 12), bool), KalmanConfig())
    assert ade[0] == pytest.approx(0.0, abs=1e-9) and fde[0] == pytest.approx(0.0, abs=1e-9)


def test_turn_has_hand_computed_ade_and_fde():
    # straight history along +x (1 m/step), future turns 90 degrees: prediction (7 + k, 0), truth (7, k)
    hist = _line(8)[None]
    fut = np.stack([np.full(12, 7.0), np.arange(1, 13.0)], -1)[None]
    ade, fde = kalman_errors(hist, np.ones((1, 8), bool), fut, np.ones((1, 12), bool), KalmanConfig())
    k = np.arange(1, 13)
    assert fde[0] == pytest.approx(12 * np.sqrt(2), rel=1e-9)
    assert ade[0] == pytest.approx(np.mean(k * np.sqrt(2)), rel=1e-9)


def test_fde_at_last_valid_future_step_and_nan_without_future():
    hist = _line(8)[None].repeat(2, 0)
    fut = np.stack([np.full(12, 7.0), np.arange(1, 13.0)], -1)[None].repeat(2, 0)
    mask = np.ones((2, 12), bool)
    mask[0, 6:] = False                                           # last valid step k = 6
    mask[1] = False
    ade, fde = kalman_errors(hist, np.ones((2, 8), bool), fut, mask, KalmanConfig())
    assert fde[0] == pytest.approx(6 * np.sqrt(2), rel=1e-9)
    assert np.isnan(fde[1]) and np.isnan(ade[1])


def test_predictions_min_fde_takes_the_best_of_k_modes():
    fut = _line(12, 1.0)[None]
    modes = np.stack([fut[0] + (0.0, 3.0), fut[0] + (4.0, 0.0), fut[0] + (0.0, 1.0)])[None]   # [1, 3, 12, 2]
    mask = np.ones((1, 12), bool)
    assert predictions_min_fde(modes, fut, mask)[0] == pytest.approx(1.0)
    assert predictions_min_fde(modes, fut, mask, k=2)[0] == pytest.approx(3.0)
