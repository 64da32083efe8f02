"""From line integrals of attenuation to stored pixel values.

Physics first: the expected quanta behind the patient follow Beer-Lambert, I0 * exp(-A), on a
beam shaped by the field (image-intensifier circle or collimator blades, which pass a few per
cent), vignetting and the anode heel; scatter adds a smooth haze. Quantum noise is drawn in the
square-root domain ((sqrt(lambda) + z / 2)^2 has the mean and variance of a Poisson count of
lambda), before the detector's blur, so the blur correlates it as a scintillator does; veiling
glare adds a long tail. Electronic noise, saturation of the detector, then the processing an
angiography system applies: a logarithmic or a linear transfer, mask subtraction for DSA, a
motion-adaptive recursive temporal filter (lag), edge enhancement, and the display window with its gamma and
clipping, fixed on the first frame the way the automatic brightness control settles.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


LAG_NOISE_MULTIPLE = 3.0  # a change this many noise sigmas wide passes the lag filter unfiltered


@dataclass(frozen=True)
class Detector:
    size: int
    mode: str  # cine, fluoro, dsa
    mapping: str  # log, linear
    median_counts: float  # the automatic brightness control's aim, quanta per pixel
    electronic_sigma: float  # counts
    blur_px: float  # the scintillator's core spread (sigma)
    glare_weight: float
    glare_px: float
    scatter_fraction: float
    scatter_px: float
    saturation_quantile: float | None  # detector saturates at this quantile of frame 0's counts
    lag: float  # recursive filter weight of the previous frame
    unsharp_amount: float
    unsharp_px: float
    window_quantiles: tuple[float, float]
    window_margin: float
    gamma: float

    @classmethod
    def random(cls, rng: np.random.Generator, families: dict[str, str], size: int, spacing_mm: float) -> "Detector":
        px_per_mm = 1.0 / spacing_mm
        dose = families["dose"]
        median = rng.uniform(50, 180) if dose == "low" else rng.uniform(400, 2000)
        if families["mode"] == "fluoro":
            median *= 0.6
        intensifier = families["field"] == "ii_circle"
        sharp = families["blur"] == "sharp"
        lag = {"none": 0.0, "light": rng.uniform(0.2, 0.45), "heavy": rng.uniform(0.5, 0.75)}[families["lag"]]
        saturation = families["saturation"]
        quantiles = {"none": (0.1, 99.9), "mild": (1.0, 97.0), "strong": (3.0, 88.0)}[saturation]
        margin = {"none": rng.uniform(0.04, 0.12), "mild": 0.0, "strong": 0.0}[saturation]
        gamma = {"low": rng.uniform(0.6, 0.85), "unit": 1.0, "high": rng.uniform(1.2, 1.6)}[families["gamma"]]
        return cls(
            size=size, mode=families["mode"], mapping=families["mapping"], median_counts=float(median),
            electronic_sigma=float(rng.uniform(0.3, 1.2) if families["electronic_noise"] == "low" else rng.uniform(3, 8)),
            blur_px=float((rng.uniform(0.1, 0.18) if sharp else rng.uniform(0.22, 0.4)) * px_per_mm),
            glare_weight=float(rng.uniform(0.08, 0.18) if intensifier else rng.uniform(0.01, 0.06)),
            glare_px=float(rng.uniform(4, 12) * px_per_mm),
            scatter_fraction=float(rng.uniform(0.15, 0.9)),
            scatter_px=float(rng.uniform(25, 50) * px_per_mm),
            # Subtraction cancels a saturated region to a flat nothing: DSA runs clip in the window only.
            saturation_quantile=float(rng.uniform(80, 93)) if saturation == "strong" and families["mode"] != "dsa"
            else None,
            lag=float(lag),
            unsharp_amount=float(rng.uniform(0.4, 1.3) if sharp else rng.uniform(0.0, 0.3)),
            unsharp_px=float(rng.uniform(1.0, 3.0) * px_per_mm),
            window_quantiles=quantiles, window_margin=float(margin), gamma=float(gamma),
        )

    def noise_reduction(self) -> float:
        """How much the core blur lowers the std of white noise (a 2-D Gaussian of sigma s)."""
        return float(1.0 / max(1.0, 2.0 * np.sqrt(np.pi) * self.blur_px))


def _smooth(image: np.ndarray, sigma_px: float) -> np.ndarray:
    """A wide Gaussian blur done at a reduced resolution (scatter and glare are smooth)."""
    factor = int(max(1, min(8, sigma_px // 3)))
    small = cv2.resize(image, (image.shape[1] // factor, image.shape[0] // factor), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma_px / factor)
    return cv2.resize(small, (image.shape[1], image.shape[0]), interpolation=cv2.INTER_LINEAR)


class Exposure:
    """Turns each frame's attenuation into processed values, keeping the run's state (the
    dose the brightness control chose, the lag filter, the DSA mask, the window)."""

    def __init__(self, detector: Detector, beam: np.ndarray, rng: np.random.Generator):
        self.detector = detector
        self.beam = beam  # relative fluence: field, vignetting, heel
        self.rng = rng
        self.intensity: float | None = None
        self.saturation: float | None = None
        self.reference: float = 1.0
        self.previous: np.ndarray | None = None
        self.mask_log: np.ndarray | None = None
        self._mask_attenuation: np.ndarray | None = None
        self._mask_noise: np.ndarray | None = None
        self._mask_shift: np.ndarray | None = None
        self.mask_scale: float | None = None
        self.window: tuple[float, float] | None = None
        self.last_expected: np.ndarray | None = None
        self.noise_sigma: float | None = None  # per-pixel noise of the processed values, once measured

    # -- the expected signal, shared by the noisy frame and the visibility check ---------------
    def expected(self, attenuation: np.ndarray) -> np.ndarray:
        primary = cv2.multiply(self.beam, cv2.exp(np.negative(attenuation, dtype=np.float32)))
        d = self.detector
        return cv2.scaleAdd(_smooth(primary, d.scatter_px), d.scatter_fraction, primary) * np.float32(self.intensity)

    def set_dose(self, attenuation: np.ndarray, inside: np.ndarray) -> None:
        """Automatic brightness control: the field's median count lands on the aim."""
        self.intensity = 1.0
        counts = self.expected(attenuation)
        self.intensity = self.detector.median_counts / max(float(np.median(counts[inside])), 1e-9)
        if self.detector.saturation_quantile is not None:
            self.saturation = float(np.percentile(counts[inside] * self.intensity, self.detector.saturation_quantile))
        self.reference = self.detector.median_counts

    def transfer(self, counts: np.ndarray) -> np.ndarray:
        """Log or linear transfer of (blurred) counts, relative to the brightness aim."""
        if self.saturation is not None:
            counts = np.minimum(counts, self.saturation)
        if self.detector.mapping == "log":
            return cv2.log(np.maximum(counts, np.float32(0.5))) - np.float32(np.log(self.reference))
        return counts * np.float32(1.0 / self.reference)

    def set_mask(self, mask_attenuation: np.ndarray) -> None:
        """The DSA mask: many frames averaged, so nearly noise-free, through the same chain. The
        mask's attenuation is kept, so that a pixel shift moves the anatomy and not the field."""
        self._mask_attenuation = mask_attenuation
        self._mask_noise = 0.25 * self.rng.standard_normal(mask_attenuation.shape, dtype=np.float32)
        self._mask_shift = None
        self.follow_pan(np.zeros(2))

    def follow_pan(self, shift_px: np.ndarray) -> None:
        """Pixel shift: the system moves the mask with the table, so a pan leaves only the
        heart's and the breath's misregistration."""
        if self._mask_attenuation is None:
            return
        shift = np.round(np.asarray(shift_px, float), 2)
        if self._mask_shift is not None and np.array_equal(shift, self._mask_shift):
            return
        self._mask_shift = shift
        attenuation = self._mask_attenuation
        if float(np.abs(shift).max()) > 0:
            matrix = np.float32([[1, 0, shift[0]], [0, 1, shift[1]]])
            attenuation = cv2.warpAffine(attenuation, matrix, (attenuation.shape[1], attenuation.shape[0]),
                                         flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
        counts = cv2.GaussianBlur(self.expected(attenuation), (0, 0), self.detector.blur_px)
        counts = counts + np.sqrt(np.maximum(counts, 0)) * self._mask_noise
        self.mask_log = self.transfer(np.maximum(counts, 0.5))
        if self.mask_scale is None:  # linear subtraction is scaled by the mask's typical level
            self.mask_scale = max(float(np.median(self.mask_log[::4, ::4])), 1e-6)

    def subtract(self, values: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        if mask is None:
            return values
        if self.detector.mapping == "log":
            return values - mask
        return (values - mask) * np.float32(1.0 / self.mask_scale)

    # -- one noisy frame ---------------------------------------------------------------------
    def _normal(self, shape: tuple[int, int]) -> np.ndarray:
        """Standard normal noise: OpenCV's generator (three times numpy's speed here), seeded from
        the run's own stream so that a run repeats."""
        out = np.empty(shape, np.float32)
        cv2.setRNGSeed(int(self.rng.integers(1, 2 ** 31 - 1)))
        cv2.randn(out, 0.0, 1.0)
        return out

    def frame(self, attenuation: np.ndarray) -> np.ndarray:
        d = self.detector
        expected = self.expected(attenuation).astype(np.float32)
        self.last_expected = expected
        root = cv2.scaleAdd(self._normal(expected.shape), 0.5, cv2.sqrt(expected))
        counts = cv2.GaussianBlur(cv2.multiply(root, root), (0, 0), d.blur_px)
        counts = cv2.addWeighted(counts, 1 - d.glare_weight, _smooth(counts, d.glare_px), d.glare_weight, 0.0)
        counts = cv2.scaleAdd(self._normal(counts.shape), d.electronic_sigma, counts)
        values = self.subtract(self.transfer(counts), self.mask_log)
        if d.lag > 0 and self.previous is not None:
            # Motion-adaptive recursive filter: where a pixel changed by more than the noise
            # explains, it follows the new frame.
            change = values - self.previous
            sigma = 1.4826 * float(np.median(np.abs(change[::4, ::4]))) + 1e-6
            weight = d.lag * np.clip(1.0 - np.abs(change) / (LAG_NOISE_MULTIPLE * sigma), 0.0, 1.0)
            values = values - weight * change
            self.noise_sigma = sigma / np.sqrt(2.0)
        self.previous = values
        if d.unsharp_amount > 0:
            values = values + d.unsharp_amount * (values - _smooth(values, d.unsharp_px))
        return values.astype(np.float32)

    def set_window(self, values: np.ndarray, inside: np.ndarray) -> None:
        low_q, high_q = self.detector.window_quantiles
        if self.mask_log is not None:
            # Subtracted: flat background at zero, contrast and devices below, residue round it.
            low = float(np.percentile(values[inside], low_q / 4))
            high = max(float(np.percentile(values[inside], 99.9)), 0.35 * abs(low))
            if high_q < 90:  # a narrow, bright-clipping window
                high = 0.5 * high
        else:
            low, high = (float(v) for v in np.percentile(values[inside], [low_q, high_q]))
        span = max(high - low, 1e-6)
        margin = self.detector.window_margin * span
        self.window = (low - margin, high + margin)

    def display(self, values: np.ndarray) -> np.ndarray:
        """Display values in [0, 1], dense dark (the window and gamma of the run)."""
        low, high = self.window
        unit = np.clip((values - low) * np.float32(1.0 / (high - low)), 0.0, 1.0).astype(np.float32)
        return unit if self.detector.gamma == 1.0 else cv2.pow(unit, self.detector.gamma)

    def display_slope(self, values: np.ndarray) -> np.ndarray:
        """d display / d value (for the noise the display shows)."""
        low, high = self.window
        unit = np.clip((values - low) / (high - low), 1e-4, 1.0)
        inside = ((values > low) & (values < high)).astype(np.float32)
        return inside * self.detector.gamma * unit ** (self.detector.gamma - 1) / (high - low)


def field_and_beam(rng: np.random.Generator, field: str, vignetting: str, size: int,
                   spacing_mm: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """The open field (1 inside, a soft edge) and the relative fluence on the detector."""
    coords = np.arange(size, dtype=np.float32) + 0.5
    x, y = np.meshgrid(coords, coords)
    centre = size / 2 + rng.uniform(-0.03, 0.03, 2) * size
    r = np.hypot(x - centre[0], y - centre[1])
    notes: dict = {"field": field}
    if field == "ii_circle":
        radius = rng.uniform(0.45, 0.5) * size
        opening = 0.5 + 0.5 * np.tanh((radius - r) / (1.0 + 0.002 * size))
        transmission = 0.0
        notes["radius_px"] = round(float(radius), 1)
    else:
        opening = np.ones((size, size), np.float32)
        blades = 0 if field == "flat_panel" else int(rng.integers(2, 5))
        edge_soft = rng.uniform(1.0, 3.0) / spacing_mm * 0.3
        for _ in range(blades):
            angle = rng.uniform(0, 2 * np.pi)
            depth = rng.uniform(0.08, 0.22) * size
            normal = np.array([np.cos(angle), np.sin(angle)])
            distance = (x - size / 2) * normal[0] + (y - size / 2) * normal[1]
            limit = 0.5 * size * (abs(normal[0]) + abs(normal[1])) - depth
            opening = opening * (0.5 + 0.5 * np.tanh((limit - distance) / edge_soft))
        if field == "flat_panel":
            border = rng.uniform(0, 6) * size / 512
            edge = np.minimum.reduce([x - border, size - border - x, y - border, size - border - y])
            opening = opening * (0.5 + 0.5 * np.tanh(edge / 1.0))
        transmission = rng.uniform(0.03, 0.1)
        notes["blades"] = blades
    strength = {"none": 0.0, "mild": rng.uniform(0.1, 0.25), "strong": rng.uniform(0.3, 0.55)}[vignetting]
    falloff = 1 - strength * (r / (0.5 * size)) ** 2
    heel_angle = rng.uniform(0, 2 * np.pi)
    heel = 1 + rng.uniform(0.0, 0.12) * ((x - size / 2) * np.cos(heel_angle) + (y - size / 2) * np.sin(heel_angle)) / size
    beam = (opening + (1 - opening) * transmission) * np.clip(falloff, 0.2, 1.0) * heel
    return opening.astype(np.float32), beam.astype(np.float32), notes
