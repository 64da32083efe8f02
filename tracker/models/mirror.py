"""A network answering as the mean of itself and its left-right mirror image.

Mirrored, an angiogram is still an angiogram: vessels, catheter and coil have no handedness.
The network's errors do not mirror with it, though: a look-alike that outscores the tip in a
crop often does not in the crop's mirror image. ``MirrorAverage`` tracks each crop twice, as
it is (with the template) and mirrored (with the mirrored template), in one batch of two, and
averages the raw maps (score logits, offsets, log sizes) as an ensemble of two networks would
(``tracker/models/ensemble.py``): one network's weights at twice its cost a crop.

In box coordinates (pixel corners) the mirror maps ``u`` to ``S - u``, so the grid cell at
``stride * j`` goes to the one at ``stride * (S / stride - j)``: the mirrored map, flipped back,
lies one cell to the left of the plain one. The first column has no partner there and keeps
the plain map's values; the mirrored x offsets change sign.

A trained network need not answer its mirror image's tip at the mirror image of its answer: the
network of stops 26-37, which learnt labels half a pixel up-left (a convention that does not mirror),
puts the mirrored pass's answer 0.33 px right of the plain pass's on the same tip (``mirror_offset``,
on single crops of held-out runs), so its mean carries +0.16 px in x; the shipped one, trained on
pixel-corner labels, 0.02 px. ``offset_px``, that difference, can be fitted with the weights'
confidence (``python -m benchmarks.release --mirror-offset``) and stored beside it, and the runtime
then takes it off the mirrored pass before the mean. The shipped weights carry none.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch
from torch import nn

from tracker.models.siamese import decode


class MirrorAverage(nn.Module):
    def __init__(self, network: nn.Module, offset_px: float = 0.0) -> None:
        """``offset_px``: how far right (crop px) the mirrored pass answers from the plain one on
        the same tip (``mirror_offset``); taken off the mirrored pass's x offsets."""
        super().__init__()
        self.network = network
        self.config = network.config
        self.stride = network.stride
        self.offset_px = float(offset_px)

    def template(self, z: torch.Tensor) -> torch.Tensor:
        """The template's features and its mirror image's, stacked along the batch axis."""
        return self.network.template(torch.cat([z, torch.flip(z, dims=(-1,))], dim=0))

    def track(self, template_features: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        outputs = self.network.track(template_features, torch.cat([x, torch.flip(x, dims=(-1,))], dim=0))
        averaged = {}
        for key, value in outputs.items():  # batch item 0: the crop as it is; 1: its mirror image
            back = torch.flip(value[1:2], dims=(-1,))
            if key == "offset":  # (dx, dy): x turns round; in cells, less the mirrored pass's offset
                back = torch.cat([-back[:, :1] - self.offset_px / self.stride, back[:, 1:]], dim=1)
            aligned = torch.cat([value[0:1, ..., :1], back[..., :-1]], dim=-1)
            averaged[key] = 0.5 * (value[0:1] + aligned)
        return averaged

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.track(self.template(z), x)


@torch.inference_mode()
def mirror_offset(network: nn.Module, crops: Iterable[tuple[torch.Tensor, torch.Tensor, tuple[float, float]]],
                  within_px: float = 3.0) -> dict:
    """How far right (crop px) the mirrored pass answers from the plain one: the mean, over
    ``crops`` (template, search crop, the tip's centre in the search crop), of the x difference
    between each pass's peak, where both peaks lie within ``within_px`` of the tip."""
    differences = []
    for template, search, (tip_x, tip_y) in crops:
        plain = _peak(network.track(network.template(template), search), network.stride)
        flipped = _peak(network.track(network.template(torch.flip(template, dims=(-1,))),
                                      torch.flip(search, dims=(-1,))), network.stride)
        size = search.shape[-1]
        mirrored = (size - flipped[0], flipped[1])
        if all(np.hypot(x - tip_x, y - tip_y) <= within_px for x, y in (plain, mirrored)):
            differences.append(mirrored[0] - plain[0])
    if not differences:
        raise ValueError("no crop where both passes found the tip")
    values = np.asarray(differences)
    return {"offset_px": float(values.mean()), "standard_error_px": float(values.std() / np.sqrt(values.size)),
            "crops": int(values.size)}


def _peak(outputs: dict[str, torch.Tensor], stride: int) -> tuple[float, float]:
    """The centre (crop px) the strongest cell of one pass's maps answers."""
    cells = {key: value[0].float().cpu().numpy() for key, value in decode(outputs, stride).items()}
    row, col = np.unravel_index(int(np.argmax(cells["score"])), cells["score"].shape)
    return float(cells["cx"][row, col]), float(cells["cy"][row, col])
