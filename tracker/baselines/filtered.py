"""NCC template matching fused with a state estimator (filterpy where it fits).

In every fused tracker the filter predicts where the tip will be, NCC searches
around that prediction, and the NCC peak (when its score passes a gate) updates the
filter; the reported box is centred on the filter's posterior. A poor match is
given a large measurement variance, and one below the gate is not used at all, so
the filter coasts on its motion model through a frame where the tip is hidden (with
its velocity halved per such frame), and it never leaves the image.

Motion models (time unit: one frame, distances in px):
- ``ncc+kalman``: constant velocity, linear Kalman filter.
- ``ncc+ekf``: coordinated turn (constant speed and turn rate), a nonlinear model
  whose Jacobian the extended Kalman filter linearises each frame. Tips swing on
  near-elliptic loops with each heartbeat, which a turning model follows better
  than a straight line.
- ``ncc+ukf``: the same coordinated turn, propagated through Merwe scaled sigma
  points instead of a Jacobian.
- ``ncc+particle``: damped-velocity particles weighted by the NCC score at their
  position, systematic resampling when the effective sample size falls. filterpy's
  ``systematic_resample`` draws from numpy's global random state; the tracker seeds that
  state from its own generator for the call and puts it back, so a run's track is a
  function of the tracker's seed and the frames alone (the bench's rows repeat), and the
  caller's random state is left as it was.
"""

from __future__ import annotations

import math
from abc import abstractmethod

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import ExtendedKalmanFilter, KalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter
from filterpy.monte_carlo import systematic_resample

from annotations.boxes import Box
from tracker.base import Tracker
from tracker.baselines.ncc import DEFAULT_CONTEXT, DEFAULT_SEARCH_RADIUS, Match, TemplateMatcher, confidence_from_score

# Below this NCC score a match is taken as "tip not found": the filter coasts.
MEASUREMENT_GATE = 0.35
# Heartbeat motion changes the tip's velocity by several px per frame.
ACCELERATION_STD = 3.0
TURN_RATE_STD = 0.15  # rad per frame per frame
# A heartbeat lasts at least ~10 frames at 15 fps: no loop turns faster than 2 pi / 10.
MAX_TURN_RATE = 0.6  # rad per frame
VELOCITY_DAMPING = 0.5  # particle filter, per frame
COAST_DAMPING = 0.5  # Kalman family, per frame without a usable match


def measurement_variance(score: float) -> float:
    """Half a pixel for a perfect match, growing to several pixels for a poor one."""
    std = 0.5 + 4.0 * (1.0 - float(np.clip(score, 0.0, 1.0)))
    return std * std


class FilteredNCCTracker(Tracker):
    """Predict with a filter, measure with NCC around the prediction, correct."""

    _velocity: list[int] = []  # where the velocity sits in the filter's state

    def __init__(self, search_radius: int = DEFAULT_SEARCH_RADIUS, context: int = DEFAULT_CONTEXT,
                 weights: str | None = None, device: str = "cpu"):
        self.search_radius = search_radius
        self.context = context
        self._matcher: TemplateMatcher | None = None
        self._size: tuple[float, float] = (0.0, 0.0)

    def init(self, frame: np.ndarray, box: Box) -> None:
        self._matcher = TemplateMatcher(frame, box, self.context)
        self._size = (box.width, box.height)
        self._start(*box.center)

    def update(self, frame: np.ndarray) -> tuple[Box, float]:
        if self._matcher is None:
            raise RuntimeError("init() must be called before update()")
        predicted = self._predict()
        match = self._matcher.match(frame, predicted, self._radius_around(predicted))
        self._observe(match)
        center = self._estimate()
        height, width = frame.shape[:2]
        inside = (float(np.clip(center[0], 0.0, width)), float(np.clip(center[1], 0.0, height)))
        if inside != center:
            # A filter coasting on its velocity must not fly out of the image: start it
            # again, at rest, where it left.
            self._start(*inside)
            center = inside
        return Box.from_center(*center, *self._size), confidence_from_score(self._score_of(match, center))

    def _radius_around(self, predicted: tuple[float, float]) -> int:
        return self.search_radius

    def _observe(self, match: Match) -> None:
        if match.score >= MEASUREMENT_GATE:
            self._correct(np.array(match.center), measurement_variance(match.score))
        else:
            self._coast()

    def _coast(self) -> None:
        """No usable match this frame: slow the filter down (tips swing back, they do not fly on)."""
        self._filter.x[self._velocity] *= COAST_DAMPING

    def _score_of(self, match: Match, center: tuple[float, float]) -> float:
        """How well the template matches where we report the tip (the peak, for the Kalman family)."""
        return match.score

    def _correct(self, measured: np.ndarray, variance: float) -> None:
        """Kalman-family filters fold the measured centre in here."""
        raise NotImplementedError(f"{type(self).__name__} must override _correct or _observe")

    @abstractmethod
    def _start(self, x: float, y: float) -> None: ...

    @abstractmethod
    def _predict(self) -> tuple[float, float]: ...

    @abstractmethod
    def _estimate(self) -> tuple[float, float]: ...


# --- constant velocity, linear Kalman filter ----------------------------------------
class KalmanNCCTracker(FilteredNCCTracker):
    name = "ncc+kalman"
    _velocity = [1, 3]  # state [x, vx, y, vy]

    def _start(self, x: float, y: float) -> None:
        kf = KalmanFilter(dim_x=4, dim_z=2)  # state [x, vx, y, vy]
        kf.x = np.array([x, 0.0, y, 0.0])
        kf.F = np.array([[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1], [0, 0, 0, 1]], dtype=float)
        kf.H = np.array([[1, 0, 0, 0], [0, 0, 1, 0]], dtype=float)
        kf.P = np.diag([1.0, 10.0**2, 1.0, 10.0**2])
        kf.Q = Q_discrete_white_noise(dim=2, dt=1.0, var=ACCELERATION_STD**2, block_size=2)
        self._filter = kf

    def _predict(self) -> tuple[float, float]:
        self._filter.predict()
        return float(self._filter.x[0]), float(self._filter.x[2])

    def _correct(self, measured: np.ndarray, variance: float) -> None:
        self._filter.update(measured, R=np.eye(2) * variance)

    def _estimate(self) -> tuple[float, float]:
        return float(self._filter.x[0]), float(self._filter.x[2])


# --- coordinated turn: shared by the EKF and the UKF ---------------------------------
_SMALL_TURN = 1e-4


def coordinated_turn(state: np.ndarray, dt: float = 1.0) -> np.ndarray:
    """Move ``[x, y, vx, vy, omega]`` on a circular arc for ``dt`` frames."""
    x, y, vx, vy, omega = state
    if abs(omega) < _SMALL_TURN:  # first order in omega: no division by ~0
        half_dt2 = 0.5 * dt * dt
        return np.array([
            x + vx * dt - vy * omega * half_dt2,
            y + vy * dt + vx * omega * half_dt2,
            vx - vy * omega * dt,
            vy + vx * omega * dt,
            omega,
        ])
    s, c = math.sin(omega * dt), math.cos(omega * dt)
    return np.array([
        x + (vx * s - vy * (1 - c)) / omega,
        y + (vx * (1 - c) + vy * s) / omega,
        vx * c - vy * s,
        vx * s + vy * c,
        omega,
    ])


def coordinated_turn_jacobian(state: np.ndarray, dt: float = 1.0) -> np.ndarray:
    """d coordinated_turn / d state, analytic (small-turn limit near omega = 0)."""
    _, _, vx, vy, omega = state
    jac = np.eye(5)
    if abs(omega) < _SMALL_TURN:
        half_dt2 = 0.5 * dt * dt
        jac[0, 2], jac[0, 3], jac[0, 4] = dt, -omega * half_dt2, -vy * half_dt2
        jac[1, 2], jac[1, 3], jac[1, 4] = omega * half_dt2, dt, vx * half_dt2
        jac[2, 3], jac[2, 4] = -omega * dt, -vy * dt
        jac[3, 2], jac[3, 4] = omega * dt, vx * dt
        return jac
    s, c = math.sin(omega * dt), math.cos(omega * dt)
    w2 = omega * omega
    jac[0, 2], jac[0, 3] = s / omega, -(1 - c) / omega
    jac[0, 4] = ((vx * dt * c - vy * dt * s) * omega - (vx * s - vy * (1 - c))) / w2
    jac[1, 2], jac[1, 3] = (1 - c) / omega, s / omega
    jac[1, 4] = ((vx * dt * s + vy * dt * c) * omega - (vx * (1 - c) + vy * s)) / w2
    jac[2, 2], jac[2, 3], jac[2, 4] = c, -s, -dt * (vx * s + vy * c)
    jac[3, 2], jac[3, 3], jac[3, 4] = s, c, dt * (vx * c - vy * s)
    return jac


def _turn_process_noise(dt: float = 1.0) -> np.ndarray:
    """White acceleration on x and y, white turn-rate change."""
    g = np.array([[0.5 * dt * dt, 0.0], [0.0, 0.5 * dt * dt], [dt, 0.0], [0.0, dt], [0.0, 0.0]])
    q = g @ g.T * ACCELERATION_STD**2
    q[4, 4] = (TURN_RATE_STD * dt) ** 2
    return q


_POSITION = np.array([[1.0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0]])


def _measure_position(state: np.ndarray) -> np.ndarray:
    return state[:2]


def _position_jacobian(state: np.ndarray) -> np.ndarray:
    return _POSITION


def _initial_turn_covariance() -> np.ndarray:
    return np.diag([1.0, 1.0, 10.0**2, 10.0**2, 0.3**2])


def _bounded_turn(state: np.ndarray, dt: float = 1.0) -> np.ndarray:
    moved = coordinated_turn(state, dt)
    moved[4] = np.clip(moved[4], -MAX_TURN_RATE, MAX_TURN_RATE)
    return moved


class _TurnEKF(ExtendedKalmanFilter):
    """filterpy's EKF propagates the state with F; ours moves it along the true arc."""

    def predict_x(self, u=0) -> None:
        self.x = _bounded_turn(self.x)


class EKFNCCTracker(FilteredNCCTracker):
    name = "ncc+ekf"
    _velocity = [2, 3]  # state [x, y, vx, vy, omega]

    def _start(self, x: float, y: float) -> None:
        ekf = _TurnEKF(dim_x=5, dim_z=2)
        ekf.x = np.array([x, y, 0.0, 0.0, 0.0])
        ekf.P = _initial_turn_covariance()
        ekf.Q = _turn_process_noise()
        self._filter = ekf

    def _predict(self) -> tuple[float, float]:
        ekf = self._filter
        ekf.F = coordinated_turn_jacobian(ekf.x)  # linearise at the posterior, then propagate
        ekf.predict()
        return float(ekf.x[0]), float(ekf.x[1])

    def _correct(self, measured: np.ndarray, variance: float) -> None:
        self._filter.update(measured, _position_jacobian, _measure_position, R=np.eye(2) * variance)

    def _estimate(self) -> tuple[float, float]:
        return float(self._filter.x[0]), float(self._filter.x[1])


class UKFNCCTracker(FilteredNCCTracker):
    name = "ncc+ukf"
    _velocity = [2, 3]  # state [x, y, vx, vy, omega]

    def _start(self, x: float, y: float) -> None:
        points = MerweScaledSigmaPoints(n=5, alpha=0.3, beta=2.0, kappa=0.0)
        ukf = UnscentedKalmanFilter(dim_x=5, dim_z=2, dt=1.0, fx=_bounded_turn,
                                    hx=_measure_position, points=points)
        ukf.x = np.array([x, y, 0.0, 0.0, 0.0])
        ukf.P = _initial_turn_covariance()
        ukf.Q = _turn_process_noise()
        self._filter = ukf

    def _predict(self) -> tuple[float, float]:
        self._filter.predict()
        return float(self._filter.x[0]), float(self._filter.x[1])

    def _correct(self, measured: np.ndarray, variance: float) -> None:
        self._filter.update(measured, R=np.eye(2) * variance)

    def _estimate(self) -> tuple[float, float]:
        return float(self._filter.x[0]), float(self._filter.x[1])


# --- particle filter -----------------------------------------------------------------
class ParticleNCCTracker(FilteredNCCTracker):
    """Constant-velocity particles; the NCC score map is their likelihood."""

    name = "ncc+particle"
    particles_count = 300
    # exp((score - best) / temperature): a 0.1 drop in score costs a factor e^3.3.
    temperature = 0.03
    # Position jitter beyond the velocity: heartbeat accelerations reach several px per frame^2.
    position_std = 4.0

    def __init__(self, search_radius: int = DEFAULT_SEARCH_RADIUS, context: int = DEFAULT_CONTEXT,
                 weights: str | None = None, device: str = "cpu", seed: int = 0):
        super().__init__(search_radius, context)
        self._seed = seed
        self._rng = np.random.default_rng(seed)

    def _radius_around(self, predicted: tuple[float, float]) -> int:
        """Wide enough to score every particle (within twice the usual radius)."""
        spread = float(np.abs(self._particles[:, :2] - np.array(predicted)).max())
        return int(min(2 * self.search_radius, max(self.search_radius, math.ceil(spread))))

    def _observe(self, match: Match) -> None:
        if match.score >= MEASUREMENT_GATE:
            self._weigh(match.score_at(self._particles[:, 0], self._particles[:, 1]))

    def _score_of(self, match: Match, center: tuple[float, float]) -> float:
        return float(match.score_at(*center))

    def init(self, frame: np.ndarray, box: Box) -> None:
        self._rng = np.random.default_rng(self._seed)  # each init starts the same draws
        super().init(frame, box)

    def _start(self, x: float, y: float) -> None:
        n = self.particles_count
        self._particles = np.column_stack([
            x + self._rng.normal(0, 1.0, n),
            y + self._rng.normal(0, 1.0, n),
            self._rng.normal(0, 5.0, n),
            self._rng.normal(0, 5.0, n),
        ])
        self._weights = np.full(n, 1.0 / n)

    def _predict(self) -> tuple[float, float]:
        p, n = self._particles, self.particles_count
        # Damped velocity: heartbeat motion swings back, and a cloud that coasts
        # through frames without a match must not fly off on random-walk speeds.
        p[:, 2:] = VELOCITY_DAMPING * p[:, 2:] + self._rng.normal(0, ACCELERATION_STD, (n, 2))
        p[:, :2] += p[:, 2:] + self._rng.normal(0, self.position_std, (n, 2))
        mean = np.average(p[:, :2], axis=0, weights=self._weights)
        return float(mean[0]), float(mean[1])

    def _weigh(self, scores: np.ndarray) -> None:
        likelihood = np.exp((scores - scores.max()) / self.temperature)
        weights = self._weights * likelihood + 1e-300
        self._weights = weights / weights.sum()
        effective = 1.0 / np.sum(self._weights**2)
        if effective < self.particles_count / 2:
            caller_state = np.random.get_state()
            np.random.seed(int(self._rng.integers(2**32)))
            try:
                keep = systematic_resample(self._weights)
            finally:
                np.random.set_state(caller_state)
            self._particles = self._particles[keep]
            self._weights = np.full(self.particles_count, 1.0 / self.particles_count)

    def _estimate(self) -> tuple[float, float]:
        mean = np.average(self._particles[:, :2], axis=0, weights=self._weights)
        return float(mean[0]), float(mean[1])
