"""ONNX export: the two graphs match PyTorch under onnxruntime."""

from __future__ import annotations

import numpy as np
import onnx
import onnxruntime
import pytest
import torch

from app.cli import main
from tests.tracker.tiny import tiny_model_config
from tracker.models.config import Config
from tracker.models.onnx_export import TOLERANCE, export_onnx, template_path, verify
from tracker.models.siamese import build_model
from tracker.models.weights import DEFAULT_WEIGHTS
from tracker.training.trainer import save_weights


def test_tiny_model_exports_and_matches(tmp_path):
    torch.manual_seed(0)
    network = build_model(tiny_model_config()).eval()
    template_file, track_file = export_onnx(network, tmp_path / "tiny.onnx")
    assert template_file == template_path(tmp_path / "tiny.onnx") and template_file.is_file()
    onnx.checker.check_model(onnx.load(str(track_file)))
    session = onnxruntime.InferenceSession(str(track_file), providers=["CPUExecutionProvider"])
    assert [i.name for i in session.get_inputs()] == ["template_features", "search"]
    assert [o.name for o in session.get_outputs()] == ["cls", "ctr", "offset", "size", "features"]
    assert not network.training  # export leaves the network in eval mode
    assert verify(network, track_file) <= TOLERANCE


def test_fft_correlation_refuses_to_export(tmp_path):
    network = build_model(tiny_model_config(correlation="fft"))
    with pytest.raises(ValueError, match="dft"):
        export_onnx(network, tmp_path / "fft.onnx")


def test_export_model_command(tmp_path, capsys):
    weights = tmp_path / "tiny.pt"
    save_weights(weights, build_model(tiny_model_config()), Config(model=tiny_model_config()))
    assert main(["export-model", "--onnx", str(tmp_path / "out.onnx"), "--weights", str(weights), "--search-size", "64"]) == 0
    assert "max |onnxruntime - torch|" in capsys.readouterr().out
    assert (tmp_path / "out.onnx").is_file() and (tmp_path / "out.template.onnx").is_file()
    assert main(["export-model", "--onnx", str(tmp_path / "missing" / "x.onnx"), "--weights", str(weights)]) == 2


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
def test_shipped_model_exports_and_matches(tmp_path):
    assert main(["export-model", "--onnx", str(tmp_path / "default.onnx")]) == 0
    session = onnxruntime.InferenceSession(str(tmp_path / "default.template.onnx"), providers=["CPUExecutionProvider"])
    features = session.run(None, {"template": np.zeros((1, 1, 32, 32), np.float32)})[0]
    assert features.ndim == 4
