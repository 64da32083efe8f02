"""A network answering as the mean of itself and its left-right mirror image.

Mirrored, an angiogram is still an angiogram: vessels, catheter and coil have no handedness.
The network's errors do not mirror with it, though: a look-alike that outscores the tip in a
crop often does not in the crop's mirror image. ``MirrorAverage`` tracks each crop twice, as
it is (with the template) and mirrored (with the mirrored template), in one batch of two, and
averages the raw maps (score logits, offsets, log sizes) as an ensemble of two networks would
of two networks would: one network's weights at twice its cost a crop.

In box coordinates (pixel corners) the mirror maps ``u`` to ``S - u``, so the grid cell at
``stride * j`` goes to the one at ``stride * (S / stride - j)``: the mirrored map, flipped back,
lies one cell to the left of the plain one. The first column has no partner there and keeps
the plain map's values; the mirrored x offsets change sign.
"""

from __future__ import annotations

import torch
from torch import nn



class MirrorAverage(nn.Module):
    def __init__(self, network: nn.Module) -> None:
        super().__init__()
        self.network = network
        self.config = network.config
        self.stride = network.stride

    def template(self, z: torch.Tensor) -> torch.Tensor:
        """The template's features and its mirror image's, stacked along the batch axis."""
        return self.network.template(torch.cat([z, torch.flip(z, dims=(-1,))], dim=0))

    def track(self, template_features: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        outputs = self.network.track(template_features, torch.cat([x, torch.flip(x, dims=(-1,))], dim=0))
        averaged = {}
        for key, value in outputs.items():  # batch item 0: the crop as it is; 1: its mirror image
            if key == "features":  # the crop's own features, as they are
                averaged[key] = value[0:1]
                continue
            back = torch.flip(value[1:2], dims=(-1,))
            if key == "offset":  # (dx, dy): x turns round
                back = torch.cat([-back[:, :1], back[:, 1:]], dim=1)
            aligned = torch.cat([value[0:1, ..., :1], back[..., :-1]], dim=-1)
            averaged[key] = 0.5 * (value[0:1] + aligned)
        return averaged

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.track(self.template(z), x)
