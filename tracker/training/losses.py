"""Losses: GIoU on boxes, BCE on classification and centerness, Smooth-L1 on offset and size.

    loss = lambda_1 * GIoU + lambda_2 * (BCE_cls + BCE_ctr) + lambda_3 * SmoothL1(offset, size)

BCE on classification averages positives and negatives separately and takes their mean
(pysot's balance: a 12 px tip has ~12 positive cells out of 1024). Centerness, offsets,
sizes and boxes are learned on positive cells only.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from tracker.models.siamese import decode


def giou_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """1 - GIoU for (N, 4) boxes [x1, y1, x2, y2], mean over N."""
    area_p = (predicted[:, 2] - predicted[:, 0]).clamp(min=0) * (predicted[:, 3] - predicted[:, 1]).clamp(min=0)
    area_t = (target[:, 2] - target[:, 0]).clamp(min=0) * (target[:, 3] - target[:, 1]).clamp(min=0)
    lt = torch.maximum(predicted[:, :2], target[:, :2])
    rb = torch.minimum(predicted[:, 2:], target[:, 2:])
    inter = (rb - lt).clamp(min=0).prod(dim=1)
    union = area_p + area_t - inter + 1e-7
    iou = inter / union
    enclose = (torch.maximum(predicted[:, 2:], target[:, 2:]) - torch.minimum(predicted[:, :2], target[:, :2])).clamp(min=0)
    enclose_area = enclose.prod(dim=1) + 1e-7
    return (1.0 - (iou - (enclose_area - union) / enclose_area)).mean()


def balanced_bce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    loss = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    positive = target > 0.5
    negative_loss = loss[~positive].mean()
    if positive.any():
        return 0.5 * (loss[positive].mean() + negative_loss)
    return negative_loss


def tracking_loss(outputs: dict[str, torch.Tensor], batch: dict[str, torch.Tensor], stride: int,
                  weights: tuple[float, float, float]) -> tuple[torch.Tensor, dict[str, float]]:
    cls_target = batch["cls"]
    positive = cls_target > 0.5  # (B, H, W)
    bce_cls = balanced_bce(outputs["cls"][:, 0], cls_target)
    zero = outputs["cls"].sum() * 0.0  # keeps the graph (and DDP's buckets) when no cell is positive
    if positive.any():
        bce_ctr = F.binary_cross_entropy_with_logits(outputs["ctr"][:, 0][positive], batch["ctr"][positive])
        offset_loss = F.smooth_l1_loss(outputs["offset"].permute(0, 2, 3, 1)[positive],
                                       batch["offset"].permute(0, 2, 3, 1)[positive], beta=0.2)
        size_loss = F.smooth_l1_loss(outputs["size"].permute(0, 2, 3, 1)[positive],
                                     batch["size"].permute(0, 2, 3, 1)[positive], beta=0.2)
        cells = decode(outputs, stride)
        predicted = torch.stack([cells["cx"] - cells["w"] / 2, cells["cy"] - cells["h"] / 2,
                                 cells["cx"] + cells["w"] / 2, cells["cy"] + cells["h"] / 2], dim=-1)[positive]
        target_boxes = batch["box"][:, None, None, :].expand(*positive.shape, 4)[positive]
        giou = giou_loss(predicted, target_boxes)
    else:
        bce_ctr = offset_loss = size_loss = giou = zero
    lambda_giou, lambda_bce, lambda_l1 = weights
    total = lambda_giou * giou + lambda_bce * (bce_cls + bce_ctr) + lambda_l1 * (offset_loss + size_loss) + zero
    stats = {"loss": float(total.detach()), "giou": float(giou.detach()), "bce_cls": float(bce_cls.detach()),
             "bce_ctr": float(bce_ctr.detach()), "l1_offset": float(offset_loss.detach()),
             "l1_size": float(size_loss.detach())}
    return total, stats
