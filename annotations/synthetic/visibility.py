"""Would a reader see the target in this frame?

The target's own density (a coil, a marker band, the catheter's end), less what the
system blur takes from a thin one, is compared with what lies over it: a filled vessel,
another device, clutter. Its contrast is then carried through the display chain (tone
curve, bit depth, VOI window), so a target in a clipped or crushed part of the grey
range is not seen, and set against the noise shown there (quantum and electronic noise,
the rounding, JPEG). A recursive filter leaves a moving target fainter. Out of the
field, nobody sees it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from annotations.synthetic.detector import DisplayChain
from annotations.synthetic.imaging import Exposure

MIN_CNR = 5.0  # Rose's criterion: contrast over noise, summed over the target's area, a reader needs
MIN_LEVELS = 2.0  # and at least this many grey levels of contrast on screen


@dataclass(frozen=True)
class TargetLook:
    density: float  # attenuation of the target's radiopaque part
    width: float  # its smallest extent, px (what the blur acts on)
    length: float  # its extent along the device that a reader takes in at once, px


@dataclass(frozen=True)
class Seen:
    visible: bool
    reason: str | None  # why not, where not visible
    cover: float  # densest thing over the target, as a share of the target's own (effective) density


def _peak(layer: np.ndarray, point: np.ndarray, radius: int = 2) -> float:
    size = layer.shape[0]
    col, row = (int(np.clip(round(float(v)), 0, size - 1)) for v in point)
    return float(layer[max(row - radius, 0):row + radius + 1, max(col - radius, 0):col + radius + 1].max())


def target_visibility(*, look: TargetLook, frame: int, point: np.ndarray, reference: np.ndarray,
                      chest_reference: np.ndarray, field_mask: np.ndarray, exposure: Exposure,
                      chain: DisplayChain, expected_grey: float, attenuation: float, vessel_layer: np.ndarray,
                      device_cover: float, contrast_cover: float, chest_clutter: np.ndarray | None, heart_clutter: np.ndarray | None,
                      step_px: float) -> Seen:
    """``point`` is the target in this frame, ``reference`` where it lies in the heart's reference
    frame (the vessel map's), ``chest_reference`` in the chest's; ``expected_grey`` the noise-free
    grey level on it; ``device_cover`` the densest other device over it; ``step_px`` how far it
    moved since the last frame; ``contrast_cover`` contrast in the target's own device over it (an
    inflated balloon)."""
    size = field_mask.shape[0]
    if not (0 <= point[0] < size and 0 <= point[1] < size):
        return Seen(False, "outside_field", 0.0)
    col, row = int(point[0]), int(point[1])
    if field_mask[row, col] < 0.5:
        return Seen(False, "outside_field", 0.0)
    # The target's peak survives blur in proportion to its width against the blur's.
    own = look.density * min(1.0, look.width / (2.5 * exposure.system_blur + 1e-6))
    contrast_over = max(_peak(vessel_layer, reference), contrast_cover)
    clutter_over = 0.0
    if exposure.look != "dsa":  # subtraction removes the static clutter with the anatomy
        if chest_clutter is not None:
            clutter_over = max(clutter_over, _peak(chest_clutter, chest_reference))
        if heart_clutter is not None:
            clutter_over = max(clutter_over, _peak(heart_clutter, reference))
    cover = max(contrast_over, device_cover, clutter_over) / max(own, 1e-6)

    # Contrast on screen: the display curve between the target and the background beside it. The
    # recursive filter blends a moving target with the background it covered a frame before.
    blend = exposure.lag * min(1.0, step_px / (look.width + 1.0))
    background = expected_grey + exposure.gain * own
    greys = np.array([expected_grey + blend * exposure.gain * own, background])
    levels = chain.curve(greys)
    shown = float(levels[1] - levels[0])
    middle = 0.5 * (greys[0] + background)
    slope = float(np.diff(chain.curve(np.array([middle - 1.0, middle + 1.0])))[0] / 2.0)
    noise = np.hypot(slope * exposure.noise_grey_levels(frame, attenuation), chain.quantisation_noise())
    # A reader integrates over the target: the noise falls with the number of grains it covers
    # (a grain is the noise's correlation area, about (2 sqrt(pi) sigma)^2 px).
    grain = max(1.0, (2 * np.sqrt(np.pi) * exposure.grain_blur) ** 2)
    cnr = shown / max(noise, 1e-6) * np.sqrt(max(1.0, look.width * look.length / grain))

    # Inside or behind a filled vessel of similar density the target loses its edge.
    if contrast_over > 1.0 * own or (contrast_over > 0.6 * own and cnr < 2 * MIN_CNR):
        return Seen(False, "dense_contrast", cover)
    if device_cover > 1.2 * own:
        return Seen(False, "behind_device", cover)
    if clutter_over > 1.2 * own:
        return Seen(False, "behind_clutter", cover)
    if shown >= MIN_LEVELS and cnr >= MIN_CNR:
        return Seen(True, None, cover)
    if frame in exposure.low_dose_frames:
        return Seen(False, "low_dose", cover)
    if shown < MIN_LEVELS:
        tones = chain.tone_curve(greys)
        clipped = tones[0] <= 0.0 or tones[1] >= 1.0 or levels[0] <= 0.5 or levels[1] >= 254.5
        return Seen(False, "clipped" if clipped else "faint", cover)
    return Seen(False, "noise", cover)
