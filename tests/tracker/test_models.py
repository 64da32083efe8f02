"""Shapes and gradients of every part of the network, and the strict config."""

from __future__ import annotations

import pytest
import torch

from tests.tracker.tiny import tiny_model_config
from tracker.models.backbone import build_backbone
from tracker.models.config import Config, ModelConfig, parse_overrides
from tracker.models.heads import build_head
from tracker.models.layers import group_count
from tracker.models.neck import build_neck
from tracker.models.siamese import build_model, decode, parameter_count
from tracker.models.transformer import build_encoder, sinusoidal_positions


def test_config_rejects_unknown_keys_and_converts_text():
    config = Config()
    config.merge({"model.neck_channels": "32", "train.lr": "0.5", "epochs": "3"})
    assert config.model.neck_channels == 32 and config.train.lr == 0.5 and config.train.epochs == 3
    with pytest.raises(KeyError, match="neck_chanels"):
        config.merge({"model.neck_chanels": "32"})
    with pytest.raises(KeyError):
        config.merge({"optimizer.lr": "0.1"})
    with pytest.raises(KeyError):
        Config.from_dict({"model": {"colour": "red"}})
    with pytest.raises(ValueError):
        config.merge({"model.neck_channels": "many"})
    assert Config.from_dict(config.to_dict()).to_dict() == config.to_dict()
    assert parse_overrides(["a=1", "b.c = x"]) == {"a": "1", "b.c": "x"}
    with pytest.raises(ValueError):
        parse_overrides(["novalue"])


def test_group_norm_uses_32_groups_where_the_channels_allow():
    assert group_count(64) == 32 and group_count(48) == 24 and group_count(16) == 16 and group_count(7) == 7


@pytest.mark.parametrize("name, size", [("light", 64), ("resnet18", 64), ("resnet50", 64)])
def test_backbones_give_four_levels_with_declared_channels_and_strides(name, size):
    backbone = build_backbone(ModelConfig(backbone=name, backbone_width=8))
    features = backbone(torch.randn(1, 1, size, size))
    assert len(features) == 4
    for feature, channels, stride in zip(features, backbone.channels, backbone.strides):
        assert feature.shape == (1, channels, size // stride, size // stride)


def test_unknown_backbone_is_an_error():
    with pytest.raises(KeyError):
        build_backbone(ModelConfig(backbone="vgg"))


def test_neck_fuses_levels_at_the_fuse_stride():
    config = tiny_model_config()
    backbone = build_backbone(config)
    neck = build_neck(config, backbone.channels, backbone.strides)
    fused = neck(backbone(torch.randn(2, 1, 64, 64)), (16, 16))
    assert fused.shape == (2, config.neck_channels, 16, 16)


def test_transformer_keeps_shapes_and_positions_depend_on_place():
    config = tiny_model_config()
    encoder = build_encoder(config)
    template, search = torch.randn(2, 16, 8, 8), torch.randn(2, 16, 16, 16)
    out_t, out_s = encoder(template, search)
    assert out_t.shape == template.shape and out_s.shape == search.shape
    positions = sinusoidal_positions(4, 5, 16)
    assert positions.shape == (20, 16) and not torch.allclose(positions[0], positions[1])
    (out_t.sum() + out_s.sum()).backward()
    assert encoder.out.weight.grad is not None and encoder.out.weight.grad.abs().sum() > 0


def test_head_outputs_and_decode():
    config = tiny_model_config()
    head = build_head(config)
    outputs = head(torch.randn(1, 2 * config.neck_channels, 16, 16))
    assert {k: tuple(v.shape) for k, v in outputs.items()} == {
        "cls": (1, 1, 16, 16), "ctr": (1, 1, 16, 16), "offset": (1, 2, 16, 16), "size": (1, 2, 16, 16)}
    cells = decode(outputs, 4)
    assert cells["score"].min() >= 0 and cells["score"].max() <= 1
    # With zero offsets the centres are the grid points: stride * index.
    outputs["offset"] = torch.zeros_like(outputs["offset"])
    cells = decode(outputs, 4)
    assert cells["cx"][0, 3, 5] == 20.0 and cells["cy"][0, 3, 5] == 12.0


def test_model_shapes_gradients_and_cached_template():
    torch.manual_seed(0)
    model = build_model(tiny_model_config())
    z, x = torch.randn(2, 1, 32, 32), torch.randn(2, 1, 64, 64)
    outputs = model(z, x)
    assert outputs["cls"].shape == (2, 1, 16, 16) and outputs["offset"].shape == (2, 2, 16, 16)
    sum(v.sum() for v in outputs.values()).backward()
    without_gradient = [n for n, p in model.named_parameters() if p.grad is None]
    assert without_gradient == []
    model.eval()
    with torch.no_grad():
        features = model.template(z)
        cached = model.track(features, x)
        direct = model(z, x)
        wide = model.track(features, torch.randn(2, 1, 128, 128))  # re-detection crop
    for key in cached:
        torch.testing.assert_close(cached[key], direct[key])
    assert wide["cls"].shape == (2, 1, 32, 32)
    assert parameter_count(model) > 0


def test_batchnorm_folding_keeps_the_outputs():
    from tracker.models.fuse import fuse_batchnorm

    torch.manual_seed(1)
    model = build_model(tiny_model_config())
    model.train()
    with torch.no_grad():  # give the running statistics something to fold
        model(torch.randn(4, 1, 32, 32) * 3, torch.randn(4, 1, 64, 64) * 3)
    model.eval()
    z, x = torch.randn(1, 1, 32, 32), torch.randn(1, 1, 64, 64)
    with torch.no_grad():
        before = model(z, x)
        fuse_batchnorm(model)
        after = model(z, x)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    for key in before:
        torch.testing.assert_close(after[key], before[key], atol=1e-4, rtol=1e-4)


def _two_networks(tmp_path, seed: int):
    """Two tiny networks and their weights files m0.pt and m1.pt."""
    from tracker.training.trainer import save_weights

    torch.manual_seed(seed)
    members = [build_model(tiny_model_config()).eval() for _ in range(2)]
    paths = [tmp_path / f"m{index}.pt" for index in range(2)]
    for network, path in zip(members, paths):
        save_weights(path, network, Config(model=tiny_model_config()), half=False)
    return members, paths


def test_an_average_of_networks_is_one_network_holding_the_mean_of_their_weights(tmp_path):
    from annotations.errors import BadInputError
    from tracker.models.siamese import SiameseNet
    from tracker.models.weights import load_weights, save_average
    from tracker.training.trainer import save_weights

    members, paths = _two_networks(tmp_path, seed=5)
    save_average(tmp_path / "mean.pt", paths)
    loaded = load_weights(tmp_path / "mean.pt")
    assert isinstance(loaded.network, SiameseNet)
    written = torch.load(tmp_path / "mean.pt", weights_only=True)["state_dict"]
    first, second = (network.state_dict() for network in members)
    for key, value in first.items():
        if value.is_floating_point():
            torch.testing.assert_close(written[key], (value + second[key]) / 2)
        else:  # counters (BatchNorm's batches seen) are the first member's
            assert torch.equal(written[key], value)
    assert any(not torch.allclose(written[k], first[k]) for k in first if first[k].is_floating_point())
    # fp16 members give an fp16 network, averaged in fp32
    halves = []
    for index, network in enumerate(members):
        halves.append(tmp_path / f"h{index}.pt")
        save_weights(halves[-1], network, Config(model=tiny_model_config()))
    save_average(tmp_path / "half.pt", halves)
    half = torch.load(tmp_path / "half.pt", weights_only=True)["state_dict"]
    stored = [torch.load(p, weights_only=True)["state_dict"] for p in halves]
    key = next(k for k, v in half.items() if v.is_floating_point())
    assert half[key].dtype == torch.float16
    torch.testing.assert_close(half[key], ((stored[0][key].float() + stored[1][key].float()) / 2).half())
    other = tmp_path / "other.pt"
    narrow = tiny_model_config(head_channels=8)
    save_weights(other, build_model(narrow), Config(model=narrow))
    with pytest.raises(BadInputError, match="configs differ"):
        save_average(tmp_path / "mixed.pt", [paths[0], other])
