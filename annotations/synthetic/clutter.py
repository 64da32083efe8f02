"""What else lies in the field: the look-alikes that are not the target's device.

- sternal wires: dense twisted loops down the sternum (chest wall, moves with breathing);
- ECG electrodes: a dense snap in a faint pad, with its lead running out of the field;
- surgical clips on a bypass graft: short dense bars, strong look-alikes of marker bands
  (on the heart, so they beat with it);
- a pacing lead ending in a dense electrode, a look-alike of a wire's coil (on the heart);
- a second (buddy) wire in another branch, with its own coil tip;
- bone edges: the long cortical edges of a clavicle or scapula.

Static clutter is drawn once into two attenuation layers (one moving with the chest,
one with the heart), which the scene adds to the anatomy; the second wire is drawn each
frame like the first. Every look-alike point is named with the layer it moves with.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from annotations.synthetic.devices import Guidewire, InsertionSchedule, Stroke, _bezier, draw_device

KINDS = ("sternal_wires", "electrodes", "clips", "pacing_lead", "second_wire", "bone_edges")
_COUNTS = {"none": (0, 0), "sparse": (1, 2), "busy": (3, 5)}


@dataclass(frozen=True)
class LookAlike:
    kind: str
    point: np.ndarray  # (2,) reference point, cv2 coordinates
    cardiac: bool  # moves with the heart (else with the chest only)


@dataclass
class Clutter:
    kinds: tuple[str, ...]
    chest: np.ndarray  # (H, W) attenuation moving with the chest
    heart: np.ndarray  # (H, W) attenuation moving with the heart
    look_alikes: list[LookAlike] = field(default_factory=list)
    second_wire: Guidewire | None = None
    second_schedule: InsertionSchedule | None = None


def _add(layer: np.ndarray, strokes: list[Stroke]) -> None:
    drawn = draw_device(strokes, layer.shape[0])
    if drawn is not None:
        drawn.add_to(layer)


def _sternal_wires(rng, layer, size, mm, looks):
    x = rng.uniform(0.2, 0.8) * size
    y = rng.uniform(-0.1, 0.4) * size
    tilt = rng.uniform(-0.35, 0.35)
    for _ in range(int(rng.integers(2, 6))):
        centre = np.array([x, y], np.float32)
        half_width, half_height = rng.uniform(3, 8) * mm, rng.uniform(0.6, 2.0) * mm
        t = np.linspace(0, 2 * np.pi, 48)
        loop = np.stack([half_width * np.cos(t), half_height * np.sin(t)], 1)
        angle = tilt + rng.normal(0, 0.15)
        rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        loop = (loop @ rotation.T + centre).astype(np.float32)
        density = rng.uniform(0.5, 1.1)
        width = rng.uniform(0.35, 0.6) * mm
        strokes = [Stroke(loop, width, density)]
        # The twisted ends: a short dense helix off one side of the loop.
        side = rng.choice([-1.0, 1.0])
        base = centre + side * half_width * rotation[:, 0]
        direction = rotation @ np.array([side * np.cos(0.6), np.sin(0.6) * rng.choice([-1, 1])])
        length = rng.uniform(2, 5) * mm
        s = np.linspace(0, length, 16)[:, None]
        normal = np.array([-direction[1], direction[0]])
        helix = base + s * direction + np.sin(s * 2.5 / mm) * normal * 0.5 * mm
        strokes += [Stroke(helix.astype(np.float32), width * 1.3, density * 1.2),
                    Stroke((base + s * direction).astype(np.float32), width * 1.8, density * 0.6, add=True)]
        _add(layer, strokes)
        looks.append(LookAlike("sternal_wire", (base + 0.5 * length * direction).astype(np.float32), False))
        y += rng.uniform(12, 25) * mm
        x += rng.normal(0, 2) * mm


def _electrodes(rng, layer, size, mm, looks):
    for _ in range(int(rng.integers(1, 4))):
        centre = rng.uniform(0.05, 0.95, 2).astype(np.float32) * size
        snap = rng.uniform(2.5, 4.5) * mm
        t = np.linspace(0, 2 * np.pi, 40)
        ring = centre + rng.uniform(8, 14) * mm * np.stack([np.cos(t), np.sin(t)], 1)
        angle = rng.uniform(0, 2 * np.pi)
        far = centre + size * 1.2 * np.array([np.cos(angle), np.sin(angle)])
        bend = centre + rng.uniform(-0.3, 0.3, 2) * size
        lead = _bezier(centre, bend, 0.5 * (bend + far) + rng.normal(0, 0.1, 2) * size, far, 120)
        _add(layer, [Stroke(ring.astype(np.float32), rng.uniform(1.0, 2.5) * mm, rng.uniform(0.03, 0.1)),
                     Stroke(lead, rng.uniform(0.4, 0.9) * mm, rng.uniform(0.08, 0.3)),
                     Stroke(np.stack([centre, centre + 0.01]), snap, rng.uniform(0.4, 1.0), add=True)])
        looks.append(LookAlike("electrode", centre, False))


def _clips(rng, layer, size, mm, heart_center, looks):
    start = np.asarray(heart_center, np.float32) + rng.normal(0, 0.2, 2).astype(np.float32) * size
    heading = rng.uniform(0, 2 * np.pi)
    count = int(rng.integers(2, 7))
    for index in range(count):
        length = rng.uniform(3, 6) * mm
        angle = heading + rng.normal(0, 0.6) + np.pi / 2
        direction = np.array([np.cos(angle), np.sin(angle)], np.float32)
        width = rng.uniform(0.5, 1.0) * mm
        density = rng.uniform(0.5, 1.1)
        if rng.uniform() < 0.35:  # an open V: two bars from a hinge
            spread = rng.uniform(0.15, 0.35)
            arms = [np.array([np.cos(angle + a), np.sin(angle + a)], np.float32) for a in (-spread, spread)]
            strokes = [Stroke(np.stack([start, start + length * arm]), width, density) for arm in arms]
            middle = start + 0.5 * length * direction
        else:
            strokes = [Stroke(np.stack([start - 0.5 * length * direction, start + 0.5 * length * direction]),
                              width, density)]
            middle = start
        _add(layer, strokes)
        if index < 3:
            looks.append(LookAlike("clip", middle.astype(np.float32), True))
        heading += rng.normal(0, 0.3)
        start = start + rng.uniform(5, 14) * mm * np.array([np.cos(heading), np.sin(heading)], np.float32)


def _pacing_lead(rng, layer, size, mm, heart_center, looks):
    tip = np.asarray(heart_center, np.float32) + rng.normal(0, 0.18, 2).astype(np.float32) * size
    entry = np.array([rng.uniform(0.0, 1.0) * size, -0.1 * size], np.float32)
    lead = _bezier(entry, entry + rng.normal(0, 0.25, 2) * size, tip + rng.normal(0, 0.2, 2) * size, tip, 160)
    electrode = lead[-int(max(3, rng.uniform(2, 4) * mm)):]
    _add(layer, [Stroke(lead, rng.uniform(0.8, 1.3) * mm, rng.uniform(0.25, 0.55)),
                 Stroke(electrode, rng.uniform(1.0, 1.5) * mm, rng.uniform(0.7, 1.3))])
    looks.append(LookAlike("pacing_lead_tip", lead[-1].astype(np.float32), True))


def _bone_edges(rng, layer, size, mm):
    for _ in range(int(rng.integers(1, 3))):
        a, d = rng.uniform(-0.1, 1.1, 2) * size, rng.uniform(-0.1, 1.1, 2) * size
        curve = _bezier(a, a + rng.normal(0, 0.3, 2) * size, d + rng.normal(0, 0.3, 2) * size, d, 160)
        tangent = np.gradient(curve, axis=0)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-6)
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], 1)
        width = rng.uniform(8, 20) * mm
        edge = (curve + normal * 0.5 * width).astype(np.float32)
        _add(layer, [Stroke(curve, width, rng.uniform(0.05, 0.14)), Stroke(edge, rng.uniform(0.6, 1.2) * mm,
                                                                            rng.uniform(0.06, 0.16), add=True)])


def build_clutter(rng: np.random.Generator, amount: str, size: int, pixel_spacing_mm: float,
                  heart_center: tuple[float, float], second_wire_path=None) -> Clutter:
    """``amount`` is the clutter family: "none", "sparse" or "busy". ``second_wire_path(rng)``
    gives a buddy wire along another vessel and its schedule (None where the tree has none to spare)."""
    low, high = _COUNTS[amount]
    chest = np.zeros((size, size), np.float32)
    heart = np.zeros((size, size), np.float32)
    count = int(rng.integers(low, high + 1))
    available = [k for k in KINDS if k != "second_wire" or second_wire_path is not None]
    chosen = rng.choice(available, size=min(count, len(available)), replace=False) if count else []
    kinds = tuple(sorted((str(kind) for kind in chosen), key=KINDS.index))
    mm = 1.0 / pixel_spacing_mm
    looks: list[LookAlike] = []
    clutter = Clutter(kinds, chest, heart, looks)
    for kind in kinds:
        if kind == "sternal_wires":
            _sternal_wires(rng, chest, size, mm, looks)
        elif kind == "electrodes":
            _electrodes(rng, chest, size, mm, looks)
        elif kind == "clips":
            _clips(rng, heart, size, mm, heart_center, looks)
        elif kind == "pacing_lead":
            _pacing_lead(rng, heart, size, mm, heart_center, looks)
        elif kind == "bone_edges":
            _bone_edges(rng, chest, size, mm)
        elif kind == "second_wire":
            clutter.second_wire, clutter.second_schedule = second_wire_path(rng)
    blur = 0.4 * size / 512.0
    clutter.chest = cv2.GaussianBlur(chest, (0, 0), blur) if kinds else chest
    clutter.heart = cv2.GaussianBlur(heart, (0, 0), blur) if kinds else heart
    return clutter
