"""TailConfig: every threshold of `amd label-tail`, with its rationale (docs/long-tail.md has the measurements).

Loaded with `amdcli.config.load_config(TailConfig, --config, --set ...)`; the resolved config is saved
as `tails.toml` next to every `tails.parquet`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from amdcli.errors import AmdInputError

RADIUS_RULES = ("mean_half_extent", "half_width", "half_diagonal")


@dataclass
class KalmanConfig:
    """Noise of the per-axis constant-velocity Kalman reference (Makansi et al., ICCV 2021; FEND)."""

    p0: float = 1.0          # initial state covariance P0 = p0 * I
    q: float = 1e-5          # process noise Q = q * I (per step)
    r: float = 1e-4          # measurement noise R (m^2)


@dataclass
class PredictionErrorConfig:
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    by_k: int = 0            # with --by: minFDE over the first by_k modes (0 = all modes)
    horizon_steps: int = 0   # errors over the first horizon_steps future steps (0 = the whole future);
                             # the paper's nuScenes Table 1 uses 2 s = 4 steps


@dataclass
class RiskConfig:
    """Constant-velocity disc TTC. Radius from the agent's (length, width) where known, else from the
    default size of its type. radius_rule: "half_width" r = W / 2 (the inscribed disc: boxes that do not
    touch never overlap; a car 4.5 x 1.9 m -> 0.95 m), "mean_half_extent" r = (L + W) / 4 (1.6 m),
    "half_diagonal" r = sqrt(L^2 + W^2) / 2 (the circumscribed disc, 2.44 m). On nuScenes train the
    larger discs make 4.9% / 19% of the samples "overlapping" (parked rows, queues), half_width 0%."""

    radius_rule: str = "half_width"
    pedestrian_radius_m: float = 0.2     # body footprint (shoulder half-width ~0.2-0.25 m); 0.3 m makes 11-62%
                                         # of the ETH/UCY test windows overlap (walking groups)
    cyclist_length_m: float = 1.8        # bicycle / motorcycle
    cyclist_width_m: float = 0.7
    car_length_m: float = 4.5            # car, vehicle, emergency, unknown
    car_width_m: float = 1.9
    large_length_m: float = 10.0         # truck, bus, construction
    large_width_m: float = 2.8
    along_history: bool = True           # min over every history step, not only the current frame


@dataclass
class StateThresholds:
    """Kinematic thresholds of the vehicle-state tags for vehicles (every type but pedestrian).

    Rationale and measured shares in docs/long-tail.md: comfort limits of passenger cars are about
    +-2 to 3 m/s^2 (ISO 15622 caps ACC at +2 / -3.5 m/s^2 averaged over 2 s; harsh-braking studies flag
    about 0.3 g); a lane is about 3.5 m wide, so a centre shift of 2.5 m within 3 s with no net heading
    change is a quick lane change. Each default tags about 2-4% of nuScenes train+val.
    """

    min_speed_mps: float = 2.0           # below it the heading is undefined (standing still, jitter)
    accel_window_s: float = 2.0          # longitudinal acceleration = speed change over this window / its length
                                         # (ISO 15622 ACC limits are averages over 2 s; 2 Hz boxes are noisy)
    rapid_accel_mps2: float = 2.5        # rapid acceleration: windowed acceleration above this
    rapid_decel_mps2: float = 2.5        # rapid deceleration: windowed acceleration below minus this
    lane_change_window_s: float = 3.0    # window of the lateral displacement
    lane_change_lateral_m: float = 2.5   # sharp lane change: |lateral shift| above this within the window ...
    lane_change_max_heading_deg: float = 15.0  # ... with a heading change across the window below this
    turn_window_s: float = 3.0           # window of the heading change
    sharp_turn_deg: float = 55.0         # sharp turn: |heading change| within the window above this


@dataclass
class PedestrianThresholds(StateThresholds):
    """The same tags for pedestrians (walking speed about 1.3 m/s; a lateral shift is a side-step).
    Set so that each tag holds about 1-3% of the ETH/UCY test windows but biwi_eth, whose noisier
    annotations get far more (docs/long-tail.md)."""

    min_speed_mps: float = 0.5
    accel_window_s: float = 1.6          # 4 steps at 2.5 Hz: smooths the annotation noise
    rapid_accel_mps2: float = 0.5
    rapid_decel_mps2: float = 0.5
    lane_change_window_s: float = 2.4
    lane_change_lateral_m: float = 0.8
    lane_change_max_heading_deg: float = 15.0
    turn_window_s: float = 2.4
    sharp_turn_deg: float = 70.0


@dataclass
class VehicleStateConfig:
    """`pedestrian` applies to targets of type pedestrian, `vehicle` to every other type."""

    vehicle: StateThresholds = field(default_factory=StateThresholds)
    pedestrian: PedestrianThresholds = field(default_factory=PedestrianThresholds)


@dataclass
class TailConfig:
    prediction_error: PredictionErrorConfig = field(default_factory=PredictionErrorConfig)
    risk: RiskConfig = field(default_factory=RiskConfig)
    vehicle_state: VehicleStateConfig = field(default_factory=VehicleStateConfig)
    chunk_samples: int = 4096    # samples per vectorised chunk (bounds memory of the [S, N, T_h] TTC arrays)
    figures: bool = True


def validate(cfg: TailConfig, source: str = "config") -> TailConfig:
    """Refuse settings that would silently produce nonsense (a negative window, an unknown rule)."""
    if cfg.risk.radius_rule not in RADIUS_RULES:
        raise AmdInputError(source, f"risk.radius_rule must be one of {', '.join(RADIUS_RULES)}, "
                                    f"got {cfg.risk.radius_rule!r}")
    k = cfg.prediction_error.kalman
    if min(k.p0, k.q, k.r) <= 0:
        raise AmdInputError(source, "prediction_error.kalman p0, q and r must be positive")
    if min(cfg.prediction_error.by_k, cfg.prediction_error.horizon_steps) < 0 or cfg.chunk_samples < 1:
        raise AmdInputError(source, "prediction_error.by_k and horizon_steps must be >= 0, chunk_samples >= 1")
    for group in ("vehicle", "pedestrian"):
        th = getattr(cfg.vehicle_state, group)
        for f in fields(th):
            if getattr(th, f.name) < 0 or (f.name.endswith("_window_s") and getattr(th, f.name) <= 0):
                raise AmdInputError(source, f"vehicle_state.{group}.{f.name} must be positive, "
                                            f"got {getattr(th, f.name)}")
    return cfg
