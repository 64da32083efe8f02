"""Would a reader see the target in this frame?

The check works on the frame's own noise-free signal around the box: the expected counts with
and without the target's attenuation go through the detector's blur, transfer, mask
subtraction, window and gamma, and the difference is the target's contrast on the display.
A reader sees it when

- it lies inside the open field (not outside the image, the intensifier's circle or behind a
  collimator blade) and not under burnt-in text;
- what lies over it (a filled vessel, another device) is not more than twice as dense as the
  target itself (both seen through the detector's blur): a coil inside a densely filled vessel
  much wider than itself is lost in it;
- its contrast survives the display (not clipped to black or white) and stands out of the
  noise by the Rose criterion: its mean contrast over its area is six times the noise of that
  mean (quantum noise, correlated by the blur, electronic noise, both lowered by the lag filter);
  the contrast of a target that moved is smeared by the lag filter;
- it stands out of the clutter round it: its mean contrast is at least 1.5 times the spread of
  the rest of the box (vessel edges, other devices, bone), else the eye cannot tell which dark
  thing it is.

Frames that fail are marked ``visible: false`` with the reason; they are tracked through by
the benchmark but not scored.
"""

from __future__ import annotations

import cv2
import numpy as np

from benchmarks.heldout_xa.detector import LAG_NOISE_MULTIPLE, Exposure

ROSE = 6.0
MIN_CONTRAST = 4.0 / 255.0
MAX_COVER = 2.0
MIN_CONTRAST_TO_CLUTTER = 1.5


def check(exposure: Exposure, uv: np.ndarray, box_px: float, attenuation: np.ndarray, target: np.ndarray,
          cover: np.ndarray, iodine: np.ndarray, counts: np.ndarray, opening: np.ndarray, text_mask: np.ndarray | None,
          step_px: float) -> tuple[bool, str | None, dict]:
    size = attenuation.shape[0]
    u, v = float(uv[0]), float(uv[1])
    if not (0 <= u < size and 0 <= v < size):
        return False, "out_of_image", {}
    if opening[int(v), int(u)] < 0.5:
        return False, "outside_field", {}
    d = exposure.detector
    half = int(np.ceil(box_px / 2)) + int(np.ceil(3 * d.blur_px)) + 2
    x0, y0 = max(int(u) - half, 0), max(int(v) - half, 0)
    x1, y1 = min(int(u) + half + 1, size), min(int(v) + half + 1, size)
    window = (slice(y0, y1), slice(x0, x1))
    blur = max(d.blur_px, 0.3)
    own = cv2.GaussianBlur(target[window], (0, 0), blur)
    over = cv2.GaussianBlur(cover[window], (0, 0), blur)
    box_half = box_px / 2
    cols = np.arange(x0, x1) + 0.5
    rows = np.arange(y0, y1) + 0.5
    in_box = (np.abs(rows[:, None] - v) <= box_half) & (np.abs(cols[None, :] - u) <= box_half)
    peak = float(own[in_box].max()) if in_box.any() else 0.0
    if peak <= 1e-4:
        return False, "no_signal", {}
    core = in_box & (own >= 0.3 * peak)
    if text_mask is not None and text_mask[window][core].mean() > 0.3:
        return False, "under_text", {}
    densest = core & (own >= 0.9 * peak)
    ratio = float(over[densest].max() / peak)
    if ratio > MAX_COVER:
        iodine_share = float(cv2.GaussianBlur(iodine[window], (0, 0), blur)[densest].max()) / max(float(over[densest].max()), 1e-9)
        return False, "dense_contrast" if iodine_share > 0.5 else "behind_device", {"cover": round(ratio, 3)}
    with_target = cv2.GaussianBlur(counts[window], (0, 0), blur)
    primary = exposure.intensity * exposure.beam[window]
    without = with_target + cv2.GaussianBlur(primary * (np.exp(-(attenuation[window] - target[window]))
                                                        - np.exp(-attenuation[window])), (0, 0), blur)
    mask = None if exposure.mask_log is None else exposure.mask_log[window]
    shown_with = exposure.display(exposure.subtract(exposure.transfer(with_target), mask))
    shown_without = exposure.display(exposure.subtract(exposure.transfer(without), mask))
    contrast = (shown_without - shown_with)[core]
    values = exposure.subtract(exposure.transfer(with_target), mask)[core]
    lam = np.maximum(with_target[core], 0.5)
    # Quantum noise is white before the blur, electronic noise after it; averaged over the target's
    # area, the blurred noise falls as 1 / sqrt(area) once the area exceeds the blur's.
    area = float(core.sum())
    blur_area = 4 * np.pi * d.blur_px ** 2
    quantum = np.sqrt(lam)
    per_frame = np.sqrt(quantum ** 2 / max(area, blur_area) + d.electronic_sigma ** 2 / area)
    sigma_values = per_frame / lam if d.mapping == "log" else per_frame / exposure.reference
    if d.mode == "dsa" and d.mapping == "linear" and mask is not None:
        sigma_values = sigma_values / exposure.mask_scale
    if d.lag > 0 and exposure.noise_sigma is not None:  # the first frame has nothing to lag behind
        # The filter follows a change larger than a few noise sigmas: a dense target that moved
        # keeps its contrast, a faint one is smeared towards where it was.
        change = float(np.mean(exposure.subtract(exposure.transfer(without), mask)[core] - values))
        lag = d.lag * float(np.clip(1 - abs(change) / (LAG_NOISE_MULTIPLE * exposure.noise_sigma), 0, 1))
        sigma_values = sigma_values * np.sqrt((1 - lag) / (1 + lag))
        width = max(2.0 * np.sqrt(area / np.pi), 2.0)
        contrast = contrast * ((1 - lag) + lag * max(0.0, 1 - step_px / width))
    sigma_display = float(np.mean(exposure.display_slope(values) * sigma_values))
    mean_contrast = float(contrast.mean())
    rose = mean_contrast / max(sigma_display, 1e-6)
    # Clutter: what else varies in the box (vessel edges, other devices, bone) must not vary as
    # much as the target stands out, or the eye cannot tell which dark thing is the target.
    surround = in_box & ~core
    clutter = float(shown_without[surround].std()) if surround.sum() > 4 else 0.0
    info = {"contrast": round(mean_contrast * 255, 2), "rose": round(float(rose), 2), "cover": round(ratio, 3),
            "clutter": round(clutter * 255, 2)}
    if float(contrast.max()) < MIN_CONTRAST:
        clipped = float(np.mean((shown_with[core] <= 0.0) | (shown_with[core] >= 1.0)))
        return False, "clipped" if clipped > 0.5 else "low_contrast", info
    if rose < ROSE:
        return False, "noise", info
    if mean_contrast < MIN_CONTRAST_TO_CLUTTER * clutter:
        return False, "clutter", info
    return True, None, info
