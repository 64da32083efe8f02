"""Coronary arteries on the heart's surface and the iodine that flows through them.

A vessel is a curve in the heart's surface coordinates (theta from the apex, phi round the
long axis) grown by a steered random walk in millimetres along the surface: the left tree is
a short main stem that divides into an anterior descending artery (down the anterior groove
to the apex) and a circumflex (round the atrioventricular groove), the right tree one artery
round the other side of that groove that turns down the posterior groove; side branches
(diagonals, marginals) leave at acute angles towards the apex. Each vessel samples its
centreline densely (under half a pixel apart) with its radius and its distance from the
ostium, which is what the bolus needs.

The bolus is transported, not painted: blood enters at the ostium with a concentration that
follows the injection (rise, plateau, fall, with streaming irregularities when the injection is
weak), travels at a pulsatile speed that is highest in diastole, disperses and dilutes with
distance. A sample's concentration is the injection's value at the moment its blood entered.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from benchmarks.heldout_xa.geometry import Heart

_THETA_MIN = 0.1  # stop short of the apex, where the surface coordinates pinch


@dataclass
class Vessel:
    theta: np.ndarray
    phi: np.ndarray
    height: np.ndarray  # mm above the surface
    radius: np.ndarray  # mm
    along: np.ndarray  # mm from the ostium
    parent: int | None
    name: str
    children: list[int] = field(default_factory=list)

    @property
    def length(self) -> float:
        return float(self.along[-1] - self.along[0])


def surface_metric(heart: Heart, theta: float, phi: float) -> tuple[float, float]:
    """Millimetres per radian of theta and of phi at a surface point."""
    a, b, c = heart.axes
    d_theta = np.sqrt((a * np.sin(theta)) ** 2 + (np.cos(theta)) ** 2 * ((b * np.cos(phi)) ** 2 + (c * np.sin(phi)) ** 2))
    d_phi = np.sin(theta) * np.sqrt((b * np.sin(phi)) ** 2 + (c * np.cos(phi)) ** 2)
    return float(d_theta), float(max(d_phi, 1e-3))


_WALK_MM = 0.5  # the walk's own step; its samples are then interpolated to the render step


def grow_vessel(rng: np.random.Generator, heart: Heart, start: tuple[float, float], heading: float,
                goal: float, steer: float, length_mm: float, radius: tuple[float, float], step_mm: float,
                along0: float, height_mm: float) -> dict[str, np.ndarray]:
    """A steered random walk on the surface; ``heading`` 0 points towards the base (theta up),
    pi/2 towards increasing phi; the walk is pulled towards ``goal`` with strength ``steer``.
    The walk does not depend on ``step_mm``, only its sampling does."""
    count = max(4, int(length_mm / _WALK_MM))
    theta, phi = start
    thetas, phis = [theta], [phi]
    curvature = 0.0
    r0, r1 = radius
    # Small vessels are tortuous: a slow random curvature and, below ~1.6 mm across, a corkscrew.
    wiggle = 0.5 * max(0.0, 0.8 - r0) / 0.8
    period = rng.uniform(3.0, 7.0)
    phase = rng.uniform(0, 2 * np.pi)
    for k in range(1, count):
        if k % 2 == 0:  # the turning is drawn once a millimetre
            curvature = 0.9 * curvature + rng.normal(0.0, 0.005 + 0.01 / max(r0, 0.3))
        pull = np.angle(np.exp(1j * (goal - heading)))
        corkscrew = wiggle * 2 * np.pi / period * np.cos(2 * np.pi * k * _WALK_MM / period + phase)
        heading += (curvature + steer * 0.02 * pull + corkscrew) * _WALK_MM
        d_theta, d_phi = surface_metric(heart, theta, phi)
        theta += _WALK_MM * np.cos(heading) / d_theta
        phi += _WALK_MM * np.sin(heading) / d_phi
        if theta < _THETA_MIN or theta > 0.97 * np.pi:
            break
        thetas.append(theta)
        phis.append(phi)
    walked = np.arange(len(thetas)) * _WALK_MM
    along = np.arange(0.0, walked[-1] + 1e-9, step_mm)
    thetas = np.interp(along, walked, thetas)
    phis = np.interp(along, walked, phis)
    n = len(along)
    fraction = along / max(walked[-1], 1e-9)
    radii = r0 * (r1 / r0) ** fraction
    # Calibre irregularities and, in some vessels, one stenosis (drawn per walk step, not per sample).
    wobble = np.cumsum(rng.normal(0, 1, len(walked))) * np.sqrt(_WALK_MM)
    wobble = (wobble - np.linspace(wobble[0], wobble[-1], len(walked))) / (np.abs(wobble).max() + 1e-6)
    radii = radii * (1 + 0.08 * np.interp(along, walked, wobble))
    if rng.uniform() < 0.3 and walked[-1] > 20:
        centre, width = rng.uniform(0.15, 0.8) * walked[-1], rng.uniform(1.5, 4.0)
        radii = radii * (1 - rng.uniform(0.3, 0.65) * np.exp(-0.5 * ((along - centre) / width) ** 2))
    return {"theta": thetas, "phi": phis, "height": np.full(n, height_mm) + radii,
            "radius": np.maximum(radii, 0.25), "along": along0 + along}


def build_tree(rng: np.random.Generator, heart: Heart, side: str, step_mm: float) -> tuple[list[Vessel], tuple]:
    """The vessels of one coronary tree and the ostium's surface coordinates."""
    vessels: list[Vessel] = []
    lift = rng.uniform(1.0, 3.0)  # epicardial fat under the vessels

    def add(data, parent, name) -> int:
        vessels.append(Vessel(data["theta"], data["phi"], data["height"], data["radius"], data["along"],
                              parent, name))
        if parent is not None:
            vessels[parent].children.append(len(vessels) - 1)
        return len(vessels) - 1

    anterior = rng.uniform(-0.3, 0.3)  # phi of the anterior groove
    base = rng.uniform(0.78, 0.86) * np.pi
    if side == "left":
        ostium = (base + 0.05, anterior + rng.uniform(0.5, 0.9))
        stem = add(grow_vessel(rng, heart, ostium, -np.pi / 2, -np.pi / 2, 1.0, rng.uniform(6, 14),
                               (rng.uniform(1.8, 2.3), rng.uniform(1.7, 2.0)), step_mm, 0.0, lift), None, "LM")
        start = (float(vessels[stem].theta[-1]), float(vessels[stem].phi[-1]))
        along = float(vessels[stem].along[-1])
        lad = add(grow_vessel(rng, heart, start, np.pi + rng.uniform(-0.4, 0.1), np.pi, 0.6,
                              rng.uniform(110, 160), (rng.uniform(1.5, 1.9), rng.uniform(0.45, 0.7)), step_mm,
                              along, lift), stem, "LAD")
        lcx = add(grow_vessel(rng, heart, start, np.pi / 2 + rng.uniform(0.1, 0.6), np.pi / 2 + 0.3, 0.5,
                              rng.uniform(70, 120), (rng.uniform(1.4, 1.8), rng.uniform(0.5, 0.8)), step_mm,
                              along, lift), stem, "LCx")
        mains = [(lad, "D", 1.0), (lcx, "OM", -1.0)]
    else:
        ostium = (base + 0.04, anterior - rng.uniform(0.5, 0.9))
        rca = add(grow_vessel(rng, heart, ostium, -np.pi / 2 - rng.uniform(0.0, 0.4), -np.pi / 2 - 0.2, 0.5,
                              rng.uniform(110, 150), (rng.uniform(1.7, 2.1), rng.uniform(1.0, 1.3)), step_mm,
                              0.0, lift), None, "RCA")
        end = (float(vessels[rca].theta[-1]), float(vessels[rca].phi[-1]))
        pda = add(grow_vessel(rng, heart, end, np.pi + rng.uniform(-0.3, 0.3), np.pi, 0.6, rng.uniform(50, 90),
                              (rng.uniform(0.9, 1.2), rng.uniform(0.4, 0.6)), step_mm, float(vessels[rca].along[-1]),
                              lift), rca, "PDA")
        mains = [(rca, "AM", 1.0), (pda, "SEP", -1.0)]
    # Side branches, and their own branches: alternating sides, acute angles, towards the apex.
    pending = [(main, prefix, side_sign, 1) for main, prefix, side_sign in mains]
    counter = {}
    while pending and len(vessels) < 70:
        index, prefix, side_sign, depth = pending.pop(0)
        parent = vessels[index]
        spacing = rng.uniform(6, 13) * depth
        position = rng.uniform(0.3, 1.0) * spacing
        side = side_sign if depth == 1 else rng.choice([-1.0, 1.0])
        while position < parent.length - 8:
            i = int(np.searchsorted(parent.along - parent.along[0], position))
            i = int(np.clip(i, 1, len(parent.theta) - 2))
            d_theta, d_phi = surface_metric(heart, parent.theta[i], parent.phi[i])
            local = np.arctan2((parent.phi[i + 1] - parent.phi[i - 1]) * d_phi,
                               (parent.theta[i + 1] - parent.theta[i - 1]) * d_theta)
            radius = float(parent.radius[i]) * rng.uniform(0.45, 0.75)
            if radius >= 0.35:
                heading = local + side * rng.uniform(0.35, 0.9)
                length = rng.uniform(20, 70) / depth
                counter[prefix] = counter.get(prefix, 0) + 1
                child = add(grow_vessel(rng, heart, (float(parent.theta[i]), float(parent.phi[i])), heading, np.pi,
                                        0.2, length, (radius, max(0.25, radius * 0.45)), step_mm,
                                        float(parent.along[i]), lift), index, f"{prefix}{counter[prefix]}")
                if depth < 3 and radius > 0.5:
                    pending.append((child, prefix, side, depth + 1))
            side = -side if depth == 1 or rng.uniform() < 0.6 else side
            position += rng.uniform(0.6, 1.4) * spacing
    return vessels, ostium


def path_to_leaf(vessels: list[Vessel], leaf: int) -> dict[str, np.ndarray]:
    """Surface coordinates from the ostium to the end of vessel ``leaf``, through its parents."""
    chain = []
    index: int | None = leaf
    while index is not None:
        chain.append(index)
        index = vessels[index].parent
    chain.reverse()
    parts = {key: [] for key in ("theta", "phi", "height", "radius", "along")}
    for position, i in enumerate(chain):
        vessel = vessels[i]
        stop = len(vessel.theta)
        if position + 1 < len(chain):
            child = vessels[chain[position + 1]]
            stop = int(np.searchsorted(vessel.along, child.along[0])) + 1
        for key in parts:
            parts[key].append(getattr(vessel, key)[:stop])
    joined = {key: np.concatenate(values) for key, values in parts.items()}
    keep = np.concatenate([[True], np.diff(joined["along"]) > 1e-9])
    return {key: value[keep] for key, value in joined.items()}


@dataclass(frozen=True)
class Bolus:
    """Iodine concentration (0..1 of the injected density) by time and distance from the ostium."""

    peak: float
    start_s: float
    end_s: float
    rise_s: float
    fall_s: float
    mean_speed: float  # mm/s
    pulsatility: float
    dilution_mm: float
    streaming: float  # depth of the irregularities of a weak injection
    phase_offset: float
    heart_period_s: float
    irregular: tuple[tuple[float, float, float], ...]  # (frequency, phase, weight)

    @classmethod
    def none(cls) -> "Bolus":
        return cls(0.0, 1e9, 1e9, 1.0, 1.0, 100.0, 0.0, 1e9, 0.0, 0.0, 1.0, ())

    @classmethod
    def random(cls, rng: np.random.Generator, contrast: str, timing: str, duration_s: float,
               heart_period_s: float) -> "Bolus":
        if contrast == "none":
            return cls.none()
        peak = rng.uniform(0.8, 1.0) if contrast == "dense" else rng.uniform(0.25, 0.5)
        if timing == "wash_in":
            start, end = rng.uniform(0.1, 0.45) * duration_s, duration_s + rng.uniform(1, 3)
        elif timing == "wash_out":
            start, end = -rng.uniform(2, 4), rng.uniform(0.2, 0.55) * duration_s
        elif timing == "in_out":
            start = rng.uniform(0.05, 0.3) * duration_s
            end = min(start + rng.uniform(1.2, 3.0), 0.8 * duration_s)
            end = max(end, start + 0.6)
        else:
            start, end = -rng.uniform(2, 4), duration_s + rng.uniform(1, 3)
        streaming = rng.uniform(0.15, 0.45) if contrast == "partial" else rng.uniform(0.0, 0.1)
        irregular = tuple((float(rng.uniform(0.8, 4.0)), float(rng.uniform(0, 2 * np.pi)), float(rng.uniform(0.3, 1)))
                          for _ in range(3))
        return cls(float(peak), float(start), float(end), float(rng.uniform(0.2, 0.5)), float(rng.uniform(0.3, 0.9)),
                   float(rng.uniform(120, 260)), float(rng.uniform(0.4, 0.9)), float(rng.uniform(300, 800)),
                   float(streaming), float(rng.uniform(0, 1)), float(heart_period_s), irregular)

    def _entered(self, time_s: float, along: np.ndarray) -> np.ndarray:
        """When the blood now at ``along`` passed the ostium (flow is fastest in diastole)."""
        grid = np.linspace(time_s - 8.0, time_s, 801)
        phase = np.mod(grid / self.heart_period_s + self.phase_offset, 1.0)
        speed = self.mean_speed * (1 + self.pulsatility * np.cos(2 * np.pi * (phase - 0.65)))
        travelled = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))])
        behind = travelled[-1] - travelled  # distance covered since each grid time, decreasing
        return np.interp(along, behind[::-1], grid[::-1], left=grid[-1], right=grid[0])

    def injection(self, entered: np.ndarray, along: np.ndarray | float = 0.0) -> np.ndarray:
        spread = 1.0 + np.asarray(along) / 120.0  # dispersion widens the edges downstream
        rise = 0.5 * (1 + np.tanh((entered - self.start_s) / (self.rise_s * spread)))
        fall = 0.5 * (1 - np.tanh((entered - self.end_s) / (self.fall_s * spread)))
        wave = sum(weight * np.sin(2 * np.pi * frequency * entered + phase)
                   for frequency, phase, weight in self.irregular) / max(len(self.irregular), 1)
        return self.peak * rise * fall * np.clip(1 + self.streaming * wave, 0, 1.5)

    def concentration(self, time_s: float, along: np.ndarray) -> np.ndarray:
        if self.peak == 0.0:
            return np.zeros_like(along, dtype=np.float32)
        entered = self._entered(time_s, along)
        return (self.injection(entered, along) * np.exp(-along / self.dilution_mm)).astype(np.float32)

    def in_catheter(self, time_s: float) -> float:
        """Concentration in the guiding catheter's lumen (it fills just before the vessels)."""
        if self.peak == 0.0:
            return 0.0
        return float(self.injection(np.array(time_s + 0.15)) / max(1 + self.streaming, 1))
