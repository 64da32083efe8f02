"""DEAN starts from Sobel kernels, keeps shapes, and its kernels learn."""

from __future__ import annotations

import torch

from tracker.models.dean import DEAN, SOBEL_X, SOBEL_Y, steered_sobel


def test_kernels_start_as_sobel_at_the_orientations():
    module = DEAN(channels=16, kernels=8)
    kernels = module.directional.detach()
    assert kernels.shape == (8, 1, 3, 3)
    torch.testing.assert_close(kernels[0, 0], SOBEL_X / 4)  # 0 degrees
    torch.testing.assert_close(kernels[2, 0], SOBEL_Y / 4, atol=1e-6, rtol=0)  # 90 degrees
    torch.testing.assert_close(kernels[4, 0], -SOBEL_X / 4, atol=1e-6, rtol=0)  # 180 degrees
    diagonal = (SOBEL_X + SOBEL_Y) / (4 * 2 ** 0.5)
    torch.testing.assert_close(kernels[1, 0], diagonal, atol=1e-6, rtol=0)  # 45 degrees
    torch.testing.assert_close(steered_sobel(8), kernels)


def test_edges_respond_to_an_edge_along_its_orientation():
    module = DEAN(channels=1, kernels=4)
    image = torch.zeros(1, 1, 9, 9)
    image[..., 5:] = 1.0  # dark to bright along +x
    edges = module.edges(image)[..., 1:-1, 1:-1]  # the zero padding makes edges at the border
    assert edges[0, 0].max() > 0  # 0 degrees fires
    assert edges[0, 2].max() == 0  # 180 degrees (bright to dark) does not
    assert edges[0, 1].abs().max() == 0 and edges[0, 3].abs().max() == 0  # 90 and 270: nothing


def test_output_is_the_feature_scaled_by_both_attentions():
    torch.manual_seed(0)
    module = DEAN(channels=8, kernels=8)
    feature = torch.randn(2, 8, 10, 10)
    out = module(feature)
    assert out.shape == feature.shape
    ratio = out / feature
    assert ratio.min() > 0 and ratio.max() < 1  # A_c * A_s in (0, 1)


def test_kernels_are_learnable_and_change_after_a_step():
    torch.manual_seed(0)
    module = DEAN(channels=8, kernels=8)
    before = module.directional.detach().clone()
    optimiser = torch.optim.SGD(module.parameters(), lr=0.5)
    loss = module(torch.randn(2, 8, 12, 12)).square().mean()
    loss.backward()
    assert module.directional.grad is not None and module.directional.grad.abs().sum() > 0
    optimiser.step()
    assert not torch.allclose(module.directional.detach(), before)
