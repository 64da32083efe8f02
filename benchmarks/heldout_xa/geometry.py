"""C-arm projection and the moving heart, in millimetres.

World axes (the patient on the table, seen from the detector in the AP view): x to the
patient's left, y towards the feet, z towards the X-ray source (posterior). The C-arm turns
the world about the patient's long axis (LAO/RAO) and then about x (cranial/caudal); a point
projects through a point source onto the detector, so a device nearer the source is
magnified more. Pixel coordinates are pixel corners: x right, y down, (0, 0) the top-left
corner of the image (the convention of tiptrack's boxes).

The heart is an ellipsoid whose long axis runs from base to apex. Coronary vessels and the
devices inside them are points given on that surface (polar angle theta from the apex, angle
phi round the long axis, height above the surface): every frame the ellipsoid contracts
(shorter and narrower, apex fixed), twists (apex and base turn opposite ways), swings and
rides on respiration, and the points are recomputed on it. Foreshortening, rotation and the
change of a vessel's course over the beat therefore come from the projection itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation matrix about a unit ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


@dataclass(frozen=True)
class Camera:
    size: int
    spacing_mm: float  # pixel spacing in the isocentre plane
    source_to_isocentre_mm: float
    source_to_detector_mm: float
    primary_deg: float  # LAO > 0, RAO < 0
    secondary_deg: float  # cranial > 0, caudal < 0

    @property
    def rotation(self) -> np.ndarray:
        """World -> camera (x right, y down, z towards the source)."""
        return rotation_x(np.radians(self.secondary_deg)) @ rotation_y(np.radians(self.primary_deg))

    @property
    def magnification(self) -> float:
        return self.source_to_detector_mm / self.source_to_isocentre_mm

    def to_camera(self, points: np.ndarray, pan_mm: np.ndarray | None = None) -> np.ndarray:
        """World points (..., 3) in camera coordinates; ``pan_mm`` is the table's shift (x, y)."""
        points = np.asarray(points, np.float64)
        if pan_mm is not None:
            points = points - np.array([pan_mm[0], pan_mm[1], 0.0])
        return points @ self.rotation.T

    def project(self, points: np.ndarray, pan_mm: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pixel-corner coordinates (..., 2) and the local scale in px per mm (...) of world points."""
        cam = self.to_camera(points, pan_mm)
        scale = self.source_to_isocentre_mm / (self.source_to_isocentre_mm - cam[..., 2]) / self.spacing_mm
        uv = np.stack([self.size / 2 + cam[..., 0] * scale, self.size / 2 + cam[..., 1] * scale], axis=-1)
        return uv, scale

    def ray_directions(self, uv: np.ndarray) -> np.ndarray:
        """Unit directions (camera coordinates) from the source through pixel positions ``uv``."""
        x = (uv[..., 0] - self.size / 2) * self.spacing_mm
        y = (uv[..., 1] - self.size / 2) * self.spacing_mm
        d = np.stack([x, y, np.full_like(x, -self.source_to_isocentre_mm)], axis=-1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    @property
    def source(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.source_to_isocentre_mm])


@dataclass(frozen=True)
class MotionState:
    """Where one frame sits in the heartbeat and the breath."""

    contraction: float  # 0 end-diastole .. 1 end-systole
    lagged: float  # the contraction a little earlier: with it points draw loops, not lines
    respiration: np.ndarray  # (3,) mm translation of the heart and diaphragm
    tilt: float  # radians, the heart tips forward on inspiration
    pan: np.ndarray  # (2,) table shift in mm


@dataclass(frozen=True)
class Heart:
    center: np.ndarray  # (3,) mm at end-diastole
    axes: np.ndarray  # (3,) semi-axes: long (base-apex), then the two short ones
    orientation: np.ndarray  # (3, 3) columns: base-to-apex, then the short axes
    long_shortening: float  # fraction at full contraction
    radial_shortening: float
    twist: float  # radians at full contraction, apex against base
    swing: np.ndarray  # (3,) mm translation at full contraction
    loop: np.ndarray  # (3,) mm, the part of the swing that lags

    def scaled(self, gain: float) -> "Heart":
        """The same heart with its motion amplitudes times ``gain`` (shortening kept physiological)."""
        return Heart(self.center, self.axes, self.orientation,
                     min(0.3, self.long_shortening * gain), min(0.35, self.radial_shortening * gain),
                     float(np.clip(self.twist * gain, -0.45, 0.45)), self.swing * gain, self.loop * gain)

    def pose(self, state: MotionState) -> tuple[np.ndarray, np.ndarray]:
        """Centre and semi-axes of the ellipsoid at ``state`` (before respiration)."""
        k = state.contraction
        axes = self.axes * np.array([1 - self.long_shortening * k, 1 - self.radial_shortening * k,
                                     1 - self.radial_shortening * k])
        center = self.center + self.orientation[:, 0] * (self.axes[0] - axes[0])  # the apex stays put
        return center + k * self.swing + state.lagged * self.loop, axes

    def _breathe(self, points: np.ndarray, state: MotionState) -> np.ndarray:
        tilt = rotation_x(state.tilt)
        return (points - self.center) @ tilt.T + self.center + state.respiration

    def surface(self, theta: np.ndarray, phi: np.ndarray, height: np.ndarray, state: MotionState) -> np.ndarray:
        """World points (..., 3) at surface coordinates (theta from the apex, phi, height in mm)."""
        center, axes = self.pose(state)
        turned = phi + self.twist * state.contraction * np.cos(theta)
        sin_theta = np.sin(theta)
        local = np.stack([(axes[0] + height) * np.cos(theta), (axes[1] + height) * sin_theta * np.cos(turned),
                          (axes[2] + height) * sin_theta * np.sin(turned)], axis=-1)
        return self._breathe(center + local @ self.orientation.T, state)

    def attached(self, points: np.ndarray, anchor: tuple[float, float, float], state: MotionState,
                 rest: MotionState) -> np.ndarray:
        """Points that follow a surface ``anchor`` rigidly (the distal end of a catheter)."""
        theta, phi, height = anchor
        now = self.surface(np.array(theta), np.array(phi), np.array(height), state)
        then = self.surface(np.array(theta), np.array(phi), np.array(height), rest)
        return points + (now - then)

    def ellipsoid_chord(self, camera: Camera, uv: np.ndarray, state: MotionState) -> np.ndarray:
        """Path length in mm of the rays through ``uv`` inside the heart ellipsoid."""
        center, axes = self.pose(state)
        center = self._breathe(center, state)
        tilt = rotation_x(state.tilt)
        basis = camera.rotation @ tilt @ self.orientation
        q = basis @ np.diag(1.0 / axes ** 2) @ basis.T
        c = camera.to_camera(center, state.pan)
        d = camera.ray_directions(uv)
        s = camera.source - c
        alpha = np.einsum("...i,ij,...j->...", d, q, d)
        beta = np.einsum("...i,ij,j->...", d, q, s)
        gamma = float(s @ q @ s)
        disc = beta ** 2 - alpha * (gamma - 1.0)
        return 2.0 * np.sqrt(np.maximum(disc, 0.0)) / alpha

    def far_surface_point(self, camera: Camera, uv: np.ndarray, state: MotionState) -> tuple[float, float] | None:
        """(theta, phi) where the ray through ``uv`` leaves the heart on the side away from the source."""
        center, axes = self.pose(state)
        center = self._breathe(center, state)
        basis = camera.rotation @ rotation_x(state.tilt) @ self.orientation
        q = basis @ np.diag(1.0 / axes ** 2) @ basis.T
        c = camera.to_camera(center, state.pan)
        d = camera.ray_directions(np.asarray(uv, float))
        s = camera.source - c
        alpha, beta, gamma = d @ q @ d, d @ q @ s, s @ q @ s
        disc = beta ** 2 - alpha * (gamma - 1.0)
        if disc <= 0:
            return None
        t = (-beta + np.sqrt(disc)) / alpha  # the farther root: the exit point
        point_cam = s + t * d  # relative to the centre, camera axes
        local = basis.T @ point_cam / axes
        theta = float(np.arccos(np.clip(local[0], -1, 1)))
        phi = float(np.arctan2(local[2], local[1]))
        return theta, phi


def contraction_curve(phase: np.ndarray, systole_fraction: float) -> np.ndarray:
    """Ventricular contraction over one beat: ejection, rapid filling, diastasis, atrial kick."""
    phase = np.mod(phase, 1.0)
    ejection = np.sin(0.5 * np.pi * np.clip(phase / systole_fraction, 0, 1)) ** 2
    after = np.maximum(phase - systole_fraction, 0.0)
    filling = 0.22 + 0.78 * np.exp(-(after / 0.11) ** 2)
    kick = 0.22 * np.clip((phase - 0.8) / 0.2, 0, 1) ** 2 * (3 - 2 * np.clip((phase - 0.8) / 0.2, 0, 1))
    return np.where(phase < systole_fraction, ejection, filling - kick)


@dataclass(frozen=True)
class Timeline:
    """Per frame: the beat's contraction, the breath and the table pan."""

    frame_time_s: float
    contraction: np.ndarray  # (N,)
    lagged: np.ndarray  # (N,)
    breath: np.ndarray  # (N,) 0 exhaled .. 1 inhaled
    breath_vector: np.ndarray  # (3,) mm at full inspiration
    breath_tilt: float  # radians at full inspiration
    pan: np.ndarray  # (N, 2) mm
    beat_phase: np.ndarray  # (N,) cumulative beats

    @classmethod
    def random(cls, rng: np.random.Generator, frames: int, frame_time_s: float, heart_rate_bpm: float,
               breath_hold: bool) -> "Timeline":
        times = np.arange(frames) * frame_time_s
        interval = 60.0 / heart_rate_bpm
        # Each beat has its own length (sinus rhythm varies by a few per cent).
        onsets = [-rng.uniform(0, interval)]
        while onsets[-1] < times[-1] + 2 * interval:
            onsets.append(onsets[-1] + interval * float(np.clip(1 + rng.normal(0, 0.04), 0.85, 1.15)))
        onsets = np.asarray(onsets)
        index = np.searchsorted(onsets, times, side="right") - 1
        phase = (times - onsets[index]) / (onsets[index + 1] - onsets[index])
        systole_s = 0.34 - 0.0013 * (heart_rate_bpm - 60)
        fraction = float(np.clip(systole_s / interval, 0.25, 0.55))
        delay = rng.uniform(0.05, 0.12)
        period = rng.uniform(3.0, 6.0)
        offset = rng.uniform(0, 1)
        cycle = np.mod(times / period + offset, 1.0)
        # Inspiration is quicker than expiration.
        breath = np.where(cycle < 0.4, np.sin(0.5 * np.pi * cycle / 0.4) ** 2,
                          np.cos(0.5 * np.pi * (cycle - 0.4) / 0.6) ** 2)
        if breath_hold:
            breath = 0.08 * times / max(times[-1], 1e-6) * rng.uniform(-1, 1)
        amplitude = rng.uniform(8.0, 22.0)
        vector = np.array([rng.normal(0, 0.15), 1.0, rng.normal(-0.25, 0.1)]) * amplitude
        return cls(frame_time_s, contraction_curve(phase, fraction), contraction_curve(phase - delay, fraction),
                   breath.astype(float), vector, float(rng.uniform(0.01, 0.05)), np.zeros((frames, 2)),
                   index + phase)

    def state(self, frame: int, breath_gain: float = 1.0) -> MotionState:
        return MotionState(float(self.contraction[frame]), float(self.lagged[frame]),
                           self.breath[frame] * self.breath_vector * breath_gain,
                           float(self.breath[frame] * self.breath_tilt * breath_gain), self.pan[frame])

    def with_pan(self, pan: np.ndarray) -> "Timeline":
        return Timeline(self.frame_time_s, self.contraction, self.lagged, self.breath, self.breath_vector,
                        self.breath_tilt, np.asarray(pan, float), self.beat_phase)
