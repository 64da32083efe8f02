"""A linear filter on the network's search features, fitted on this case's own frames.

The network scores any device end highly: it was trained to find the template's kind of
thing, not this case's target among look-alikes. DiMP's answer is a discriminative filter
learnt online from the case's frames; here it is fitted in closed form. Every view of the
target (the init frame, each trusted frame of the case) gives a few search crops around it,
shifted so the target is not always central; the filter (``KERNEL`` x ``KERNEL`` over the
feature channels, plus a bias) is the ridge regression of a Gaussian on the target's cell,
zero elsewhere, so the other device ends of those crops are what it learns to answer 0 to.
Its response on a new crop, clipped to [0, 1], weighs the network's score map.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

KERNEL = 3  # cells
SIGMA_CELLS = 1.0  # spread of the Gaussian label around the target's cell
RIDGE = 0.01  # regulariser, relative to the features' mean square, per counted cell
HINGE_ROUNDS = 4  # reweighted least-squares rounds of the background's hinge
BACKGROUND_LABEL = 0.05  # cells labelled under this are background
SHIFTS_PX = ((0, 0), (-24, -24), (24, -24), (-24, 24), (24, 24))  # training crops around each view


class CaseFilter:
    """Feature crops of the target's views, and the filter fitted on them."""

    def __init__(self, stride: int) -> None:
        self.stride = stride
        self._samples: list[tuple[torch.Tensor, torch.Tensor]] = []  # (patches (cells, C*K*K), labels)
        self.weights: torch.Tensor | None = None  # (1, C, K, K)
        self.bias = 0.0

    @torch.no_grad()
    def add(self, features: torch.Tensor, target: tuple[float, float]) -> None:
        """``features`` (1, C, H, W) of a search crop whose target centre lies at ``target`` (crop px)."""
        height, width = features.shape[-2:]
        rows = torch.arange(height, dtype=torch.float32)[:, None] * self.stride
        cols = torch.arange(width, dtype=torch.float32)[None, :] * self.stride
        distance2 = ((cols - target[0]) ** 2 + (rows - target[1]) ** 2) / float(self.stride) ** 2
        label = torch.exp(-0.5 * distance2 / SIGMA_CELLS ** 2)
        patches = F.unfold(features.float(), KERNEL, padding=KERNEL // 2)[0].T  # (H*W, C*K*K)
        self._samples.append((patches, label.reshape(-1)))

    @torch.no_grad()
    def fit(self) -> None:
        """Least squares on the target's cells; on the background, DiMP's hinge: a cell is only
        pulled down where the filter answers above 0, so the fit spends itself on the cells that
        look like the target (the look-alikes), not on the plain background that is most cells."""
        if not self._samples:
            raise ValueError("the case filter has no view of the target to fit on")
        patches = torch.cat([p for p, _ in self._samples]).double()
        patches = torch.cat([patches, torch.ones(len(patches), 1, dtype=patches.dtype)], dim=1)  # the bias
        labels = torch.cat([y for _, y in self._samples]).double()
        target = labels > BACKGROUND_LABEL
        scale = float((patches[:, :-1] ** 2).mean())
        ridge = RIDGE * scale * torch.eye(patches.shape[1], dtype=patches.dtype)
        ridge[-1, -1] = 0.0
        counted = torch.ones_like(target)
        for _ in range(HINGE_ROUNDS):
            rows, wanted = patches[counted], labels[counted]
            solution = torch.linalg.solve(rows.T @ rows + ridge * float(counted.sum()), rows.T @ wanted)
            counted = target | (patches @ solution > 0.0)
        # Scaled so that the mean answer at the views' own targets is 1: the ridge shrinks it.
        answers = patches @ solution
        ends = np.cumsum([len(y) for _, y in self._samples])
        peaks = [float(answers[end - len(y) + int(torch.argmax(y))]) for end, (_, y) in zip(ends, self._samples)]
        solution = solution / max(float(np.mean(peaks)), 1e-3)
        channels = (patches.shape[1] - 1) // (KERNEL * KERNEL)
        self.weights = solution[:-1].float().reshape(1, channels, KERNEL, KERNEL)
        self.bias = float(solution[-1])

    @torch.no_grad()
    def response(self, features: torch.Tensor) -> np.ndarray:
        """The filter's answer per cell of ``features`` (1, C, H, W), clipped to [0, 1]."""
        answer = F.conv2d(features.float(), self.weights, padding=KERNEL // 2)[0, 0] + self.bias
        return answer.clamp(0.0, 1.0).numpy()
