"""The tracking network run by onnxruntime, for the runtime tracker on CPU.

The network is small (136k parameters) and runs one crop at a time, so PyTorch's eager mode
spends most of a call between operators: a 96 px search crop takes 10.5 ms on one thread of
an AMD EPYC with AVX-512, against 2.6 ms for the same graph in onnxruntime (the outputs agree
to 6e-6). ``OnnxNetwork`` answers ``track`` as ``SiameseNet.track`` does, from a graph exported
in memory from the same fused network (``onnx_export.track_graph``), one graph per crop size,
built on first use and kept for the process: the export takes about 1.3 s, the session 0.05 s.
``template`` stays with PyTorch: it runs once per ``init``.
"""

from __future__ import annotations

import io

import numpy as np
import torch

from tracker.models.onnx_export import OUTPUTS, track_graph

_SESSIONS: dict[tuple[str, int, int | None], object] = {}  # (weights key, crop px, threads) -> session


def exportable(network) -> bool:
    """Whether ``network`` has an ONNX form (the 'dft' correlation; torch.fft does not export)."""
    return getattr(network.config, "correlation", None) == "dft"


class OnnxNetwork:
    """``template`` and ``track`` of ``network`` (eval mode, BatchNorm folded), the latter by
    onnxruntime. ``key`` names the weights (their sha256): sessions are shared by every
    tracker of the same weights in the process."""

    def __init__(self, network, key: str, threads: int | None = 1) -> None:
        if not exportable(network):
            raise ValueError("only the 'dft' correlation runs in onnxruntime (torch.fft has no ONNX form)")
        self.network = network
        self.key = key
        self.threads = threads

    def template(self, z: torch.Tensor) -> torch.Tensor:
        return self.network.template(z)

    def track(self, template_features: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        session = self._session(int(x.shape[-1]))
        outputs = session.run(None, {"template_features": np.ascontiguousarray(template_features.numpy()),
                                     "search": np.ascontiguousarray(x.numpy(), np.float32)})
        return {name: torch.from_numpy(value) for name, value in zip(OUTPUTS, outputs)}

    def prepare(self, size: int) -> None:
        """Build the graph for ``size`` px crops now rather than at the first crop of that size."""
        self._session(size)

    def _session(self, size: int):
        key = (self.key, size, self.threads)
        if key not in _SESSIONS:
            import onnxruntime

            buffer = io.BytesIO()
            track_graph(self.network, size, buffer)
            options = onnxruntime.SessionOptions()
            if self.threads is not None:
                options.intra_op_num_threads = self.threads
                options.inter_op_num_threads = 1
            options.graph_optimization_level = onnxruntime.GraphOptimizationLevel.ORT_ENABLE_ALL
            _SESSIONS[key] = onnxruntime.InferenceSession(buffer.getvalue(), options,
                                                          providers=["CPUExecutionProvider"])
        return _SESSIONS[key]
