"""Several networks of one recipe (trained under different seeds) answering as one.

Seeds of one recipe lose the tip on different runs: where one network's peak jumps to a
look-alike, the other's rarely does at the same frame. Averaging their raw outputs (the
score logits, the offsets and the log sizes) keeps the peak both agree on.

``template(z)`` stacks the members' template features along the channel axis, so the
ensemble has the network's interface (one tensor in, one tensor out), for the runtime and
for the ONNX export alike; ``track`` hands each member its share back.
"""

from __future__ import annotations

import torch
from torch import nn

from tracker.models.siamese import SiameseNet


class SiameseEnsemble(nn.Module):
    def __init__(self, members: list[SiameseNet]) -> None:
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one network")
        if any(member.config != members[0].config for member in members[1:]):
            raise ValueError("the members of an ensemble must share one model config")
        self.members = nn.ModuleList(members)
        self.config = members[0].config
        self.stride = members[0].stride

    def template(self, z: torch.Tensor) -> torch.Tensor:
        return torch.cat([member.template(z) for member in self.members], dim=1)

    def track(self, template_features: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        shares = template_features.chunk(len(self.members), dim=1)
        outputs = [member.track(share, x) for member, share in zip(self.members, shares)]
        return {key: torch.stack([output[key] for output in outputs]).mean(dim=0) for key in outputs[0]}

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.track(self.template(z), x)
