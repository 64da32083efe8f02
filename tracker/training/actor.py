"""The actor turns a batch into (loss, stats), and a prediction into centre error and IoU."""

from __future__ import annotations

import torch
from torch import nn

from tracker.models.config import Config
from tracker.models.siamese import decode
from tracker.training.losses import tracking_loss


class TrackingActor:
    def __init__(self, network: nn.Module, config: Config) -> None:
        self.network = network
        self.config = config
        self.stride = config.model.fuse_stride

    def __call__(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        outputs = self.network(batch["template"], batch["search"])
        train = self.config.train
        return tracking_loss(outputs, batch, self.stride, (train.lambda_giou, train.lambda_bce, train.lambda_l1))


def peak_estimate(outputs: dict[str, torch.Tensor], stride: int) -> dict[str, torch.Tensor]:
    """Per sample: the best cell's score and the score-weighted centre of its 3x3 neighbours."""
    cells = decode(outputs, stride)
    score = cells["score"]
    batch, height, width = score.shape
    flat = score.flatten(1).argmax(dim=1)
    row, col = flat // width, flat % width
    estimates = {key: [] for key in ("score", "cx", "cy", "w", "h")}
    for b in range(batch):
        r0, r1 = max(int(row[b]) - 1, 0), min(int(row[b]) + 2, height)
        c0, c1 = max(int(col[b]) - 1, 0), min(int(col[b]) + 2, width)
        weights = score[b, r0:r1, c0:c1]
        weights = weights / weights.sum().clamp(min=1e-12)
        estimates["score"].append(score[b, row[b], col[b]])
        for key in ("cx", "cy", "w", "h"):
            estimates[key].append((cells[key][b, r0:r1, c0:c1] * weights).sum())
    return {key: torch.stack(values) for key, values in estimates.items()}


def pair_metrics(outputs: dict[str, torch.Tensor], batch: dict[str, torch.Tensor], stride: int) -> dict[str, list[float]]:
    """Centre error (px) and IoU for the pairs that hold the target; the box size is the
    template's (as the runtime keeps it)."""
    estimate = peak_estimate(outputs, stride)
    has_target = batch["has_target"] > 0.5
    box = batch["box"]
    target_cx, target_cy = (box[:, 0] + box[:, 2]) / 2, (box[:, 1] + box[:, 3]) / 2
    width, height = box[:, 2] - box[:, 0], box[:, 3] - box[:, 1]
    error = torch.hypot(estimate["cx"] - target_cx, estimate["cy"] - target_cy)
    dx, dy = (estimate["cx"] - target_cx).abs(), (estimate["cy"] - target_cy).abs()
    inter = (width - dx).clamp(min=0) * (height - dy).clamp(min=0)
    iou = inter / (2 * width * height - inter).clamp(min=1e-6)
    return {"center_error": error[has_target].tolist(), "iou": iou[has_target].tolist(),
            "score_positive": estimate["score"][has_target].tolist(),
            "score_negative": estimate["score"][~has_target].tolist()}
