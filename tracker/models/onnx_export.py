"""ONNX export of the network as two graphs: template and track.

- ``<stem>.template.onnx``: ``template`` (1, 1, T, T) float crop of grey values (0-255; the
  graph normalises it) -> ``template_features`` (1, C, T/4, T/4). Run once per init.
- ``FILE`` (the tracking graph): ``template_features`` and ``search`` (1, 1, S, S) ->
  ``cls``, ``ctr`` (1, 1, S/4, S/4), ``offset``, ``size`` (1, 2, S/4, S/4) and the search crop's
  ``features`` (1, C, S/4, S/4): the same as ``SiameseNet.track``; decode them as ``tracker.models.siamese.decode`` does.

Fixed sizes (the default crops); the correlation is the DFT-as-matmul form (torch.fft
does not export), so the graphs are plain MatMul/Conv/Softmax. ``verify`` compares
onnxruntime with PyTorch on random crops: absolute difference at most ``TOLERANCE``.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from tracker.models.siamese import SiameseNet

TOLERANCE = 1e-3  # max |onnxruntime - torch| over all output maps, float32
OUTPUTS = ("cls", "ctr", "offset", "size", "features")  # the tracking graph's outputs, as SiameseNet.track names them


class _Template(nn.Module):
    def __init__(self, network: SiameseNet) -> None:
        super().__init__()
        self.network = network

    def forward(self, template: torch.Tensor) -> torch.Tensor:
        return self.network.template(template)


class _Track(nn.Module):
    def __init__(self, network: SiameseNet) -> None:
        super().__init__()
        self.network = network

    def forward(self, template_features: torch.Tensor, search: torch.Tensor):
        out = self.network.track(template_features, search)
        return tuple(out[name] for name in OUTPUTS)


def template_path(track_path: str | Path) -> Path:
    track_path = Path(track_path)
    return track_path.with_name(track_path.stem + ".template.onnx")


def export_onnx(network: SiameseNet, path: str | Path, opset: int = 17, search_size: int | None = None
                ) -> tuple[Path, Path]:
    """``search_size`` None: the model config's (the runtime tracker's crop is given by its policy)."""
    network = network.eval()
    config = network.config
    template = torch.zeros(1, 1, config.template_size, config.template_size)
    path = Path(path)
    track_graph(network, search_size or config.search_size, path, opset)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # Wrappers in eval mode: export restores the wrapper's mode afterwards, recursively.
        torch.onnx.export(_Template(network).eval(), (template,), str(template_path(path)), dynamo=False,
                          input_names=["template"], output_names=["template_features"], opset_version=opset)
    network.eval()
    return template_path(path), path


def track_graph(network, search_size: int, target: str | Path | io.BytesIO, opset: int = 17) -> None:
    """The tracking graph of ``network`` (a ``SiameseNet``, or its mirror average) for
    ``search_size`` px crops, written to ``target`` (a path, or a buffer: the runtime tracker
    builds its graphs in memory, ``tracker/models/onnx_runtime.py``)."""
    if network.config.correlation != "dft":
        raise ValueError("only the 'dft' correlation exports to ONNX (torch.fft has no ONNX form)")
    network = network.eval()
    config = network.config
    template = torch.zeros(1, 1, config.template_size, config.template_size)
    search = torch.zeros(1, 1, search_size, search_size)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        features = network.template(template)
        torch.onnx.export(_Track(network).eval(), (features, search), target if isinstance(target, io.BytesIO)
                          else str(target), dynamo=False, input_names=["template_features", "search"],
                          output_names=list(OUTPUTS), opset_version=opset)
    network.eval()


def verify(network: SiameseNet, path: str | Path, trials: int = 3, seed: int = 0) -> float:
    """Largest absolute difference between onnxruntime and PyTorch over random crops."""
    import onnxruntime

    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    template_session = onnxruntime.InferenceSession(str(template_path(path)), options, providers=["CPUExecutionProvider"])
    track_session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    config = network.config
    network.eval()
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(trials):
        template = rng.normal(size=(1, 1, config.template_size, config.template_size)).astype(np.float32)
        shape = [d if isinstance(d, int) else 1 for d in track_session.get_inputs()[1].shape]
        search = rng.normal(size=shape).astype(np.float32)
        with torch.no_grad():
            features = network.template(torch.from_numpy(template))
            expected = network.track(features, torch.from_numpy(search))
        onnx_features = template_session.run(None, {"template": template})[0]
        worst = max(worst, float(np.abs(onnx_features - features.numpy()).max()))
        outputs = track_session.run(None, {"template_features": onnx_features, "search": search})
        for name, value in zip(OUTPUTS, outputs):
            worst = max(worst, float(np.abs(value - expected[name].numpy()).max()))
    return worst
