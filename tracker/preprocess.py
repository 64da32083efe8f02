"""Mapping camera images towards the look of X-ray (the original work's zero-shot robot tests).

A phantom filmed by an RGB camera has soft contrast, colour and a bright background; the
tracker was trained on X-ray frames where the wire is dark on a mid-grey field. We map
to grayscale, compress the exposure (strong gamma), stretch contrast robustly and
equalise locally, which makes a dark wire on a light phantom read like a radiopaque one.
"""

from __future__ import annotations

import cv2
import numpy as np


def rgb_to_xray(frame: np.ndarray, gamma: float = 1.8, clip_limit: float = 3.0) -> np.ndarray:
    """RGB/BGR (H, W, 3) or gray (H, W) uint8 -> X-ray-like uint8 (H, W)."""
    gray = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    gray = gray.astype(np.float32)
    low, high = np.percentile(gray, (1.0, 99.0))
    stretched = np.clip((gray - low) / max(high - low, 1.0), 0.0, 1.0)
    exposed = np.power(stretched, gamma)  # strong exposure: background towards mid-grey, wire stays dark
    image = (exposed * 255.0).astype(np.uint8)
    clahe = cv2.createCLAHE(clipLimit=clip_limit, tileGridSize=(8, 8))
    return clahe.apply(image)
