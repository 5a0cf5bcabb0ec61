"""Model-independent reference predictors: constant velocity and a constant-velocity Kalman filter.

They rank samples by difficulty (`amd label-tail`) and serve as `amd predict --model cv|kalman`.
"""

from amdcli.baselines.constant_velocity import constant_velocity
from amdcli.baselines.kalman import kalman_cv

__all__ = ["constant_velocity", "kalman_cv"]
