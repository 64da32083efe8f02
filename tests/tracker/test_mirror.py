"""The network averaged with its mirror image: the two passes line up, the mean is mirror-symmetric,
the mirrored pass's offset is measured and taken off as one quantity, and the tracker follows a run
with it in either backend."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from annotations.synthetic import generate_case
from tracker.models.fuse import fuse_batchnorm
from tracker.models.mirror import MirrorAverage, mirror_offset
from tracker.models.siamese import decode, normalise_crop
from tracker.models.weights import DEFAULT_WEIGHTS, load_weights
from tracker.runtime import SearchPolicy, SiameseTracker
from tracker.training.processing import crop_transform, warp_crop

pytestmark = pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")

SEED = 8801  # not a training seed (those are 10000 and up)


@pytest.fixture(scope="module")
def case():
    return generate_case(SEED, frames=30, size=512)


@pytest.fixture(scope="module")
def network():
    torch.set_num_threads(1)
    return fuse_batchnorm(load_weights(None).network.eval())


@pytest.fixture(scope="module")
def to_network():
    """Where the shipped network answers a tip given in pixel corners (its label convention)."""
    return load_weights(None).config.train.network_point


def _crops(case, network, to_network, index, shift=(9.0, -6.0)):
    """The template at the first frame's tip and a search crop whose centre misses the tip by ``shift``,
    both in the network's label convention (``to_network``), as the tracker cuts them."""
    config = network.config
    tip = to_network(*case.boxes[0].center)
    template = warp_crop(case.frames[0], crop_transform(tip, config.template_size), config.template_size)
    center = to_network(*case.boxes[index].center)
    matrix = crop_transform((round(center[0] + shift[0]), round(center[1] + shift[1])), 96)
    search = warp_crop(case.frames[index], matrix, 96)
    as_tensor = lambda crop: normalise_crop(torch.from_numpy(crop)[None, None])  # noqa: E731
    return as_tensor(template), as_tensor(search), matrix


def _peak(maps, stride):
    cells = {key: value[0].numpy() for key, value in decode(maps, stride).items()}
    row, col = np.unravel_index(int(np.argmax(cells["score"])), cells["score"].shape)
    return float(cells["cx"][row, col]), float(cells["cy"][row, col])


def test_the_mirrored_pass_lines_up_with_the_plain_one(case, network, to_network):
    mirrored = MirrorAverage(network)
    visible = [i for i, v in enumerate(case.visible) if v and i > 0][:5]
    with torch.inference_mode():
        for index in visible:
            template, search, matrix = _crops(case, network, to_network, index)
            plain = _peak(network.track(network.template(template), search), network.stride)
            mean = _peak(mirrored.track(mirrored.template(template), search), network.stride)
            # A map one cell out of line would put the mean's peak 4 px (a stride) off the plain one's.
            assert np.hypot(mean[0] - plain[0], mean[1] - plain[1]) < 1.5
            tip = to_network(*case.boxes[index].center)
            truth = (tip[0] + matrix[0, 2], tip[1] + matrix[1, 2])
            assert np.hypot(mean[0] - truth[0], mean[1] - truth[1]) < 3.0


def test_a_mirrored_crop_gets_the_mirrored_answer(case, network, to_network):
    mirrored = MirrorAverage(network)
    template, search, _ = _crops(case, network, to_network, 5)
    with torch.inference_mode():
        maps = mirrored.track(mirrored.template(template), search)
        flipped = mirrored.track(mirrored.template(torch.flip(template, dims=(-1,))), torch.flip(search, dims=(-1,)))
    for key, value in maps.items():
        back = torch.flip(flipped[key], dims=(-1,))[..., :-1]  # cell 24 - j holds what cell j holds mirrored
        if key == "offset":
            back = torch.cat([-back[:, :1], back[:, 1:]], dim=1)
        # The first column has no mirror partner (it keeps the plain map); every other one is symmetric.
        assert torch.allclose(value[..., 1:], back, atol=1e-4), key


@pytest.mark.parametrize("backend", ["onnxruntime", "torch"])
def test_the_tracker_follows_a_run_with_the_mirror_average(case, backend):
    tracker = SiameseTracker(num_threads=1, policy=SearchPolicy(mirror_average=True), backend=backend)
    start = list(case.visible).index(True)
    tracker.init(case.frames[start], case.boxes[start])
    errors = []
    for frame, box, seen in zip(case.frames[start + 1:], case.boxes[start + 1:], case.visible[start + 1:]):
        answer, _ = tracker.update(frame)
        if seen:
            errors.append(answer.center_distance(box))
    assert len(errors) >= 10 and np.mean(errors) < 3.0 and np.mean(np.asarray(errors) > 5) < 0.1


def _triples(case, network, to_network, indices):
    """(template, search crop, the tip's centre in the crop) for ``mirror_offset``."""
    for index in indices:
        template, search, matrix = _crops(case, network, to_network, index)
        tip = to_network(*case.boxes[index].center)
        yield template, search, (tip[0] + matrix[0, 2], tip[1] + matrix[1, 2])


def test_the_mirror_offset_a_mean_takes_off_is_the_one_measured(case, network, to_network):
    """A mean that takes ``d`` off its mirrored pass, measured as a network, answers its own mirror
    image ``d`` px right of itself: the fit and the correction are one quantity, in one direction.
    The shipped network's own offset is not zero: that is what a mean can take off."""
    visible = [i for i, v in enumerate(case.visible) if v and i > 0][:6]
    for offset in (0.0, 0.5, -0.3):
        measured = mirror_offset(MirrorAverage(network, offset), _triples(case, network, to_network, visible))
        assert measured["crops"] >= 4
        assert abs(measured["offset_px"] - offset) < 1e-3, offset
    assert abs(mirror_offset(network, _triples(case, network, to_network, visible))["offset_px"]) > 0.05


def test_the_tracker_takes_the_offset_fitted_with_its_confidence_in_either_backend(case, network, to_network,
                                                                                   tmp_path):
    from benchmarks.evaluate import store_calibration

    weights = tmp_path / "offset.pt"
    weights.write_bytes(DEFAULT_WEIGHTS.read_bytes())
    shipped = SiameseTracker(num_threads=1).calibration
    store_calibration(weights, {**shipped, "mirror_offset_px": 0.75})
    template, search, _ = _crops(case, network, to_network, 5)
    expected = MirrorAverage(network, 0.75)
    with torch.inference_mode():
        features = expected.template(template)
        want = expected.track(features, search)
        for backend in ("onnxruntime", "torch"):
            tracker = SiameseTracker(str(weights), num_threads=1, backend=backend)
            assert tracker.mirror_offset_px == 0.75
            got = tracker.inference.track(features, search)
            for key in want:
                assert torch.allclose(got[key], want[key], atol=1e-4), (backend, key)
        # the offset moves the x offsets only, by half of it (in cells), and never the scores
        plain = MirrorAverage(network).track(features, search)
    assert torch.allclose(want["cls"], plain["cls"]) and torch.allclose(want["offset"][:, 1], plain["offset"][:, 1])
    moved = (want["offset"][:, 0] - plain["offset"][:, 0])[..., 1:]
    assert torch.allclose(moved, torch.full_like(moved, -0.75 / 2 / network.stride), atol=1e-6)


@pytest.mark.parametrize("label_offset", [None, 0.0])
def test_the_offset_fit_cuts_its_template_where_the_tracker_cuts_its_own(case, tmp_path, label_offset):
    """The mirror offset's fit sees the crops the tracker sees: its template at a run's first tip has the
    features the tracker's init makes from that tip's box, for a network that learnt the labels of before
    stop 37 (no entry: half a pixel up-left) and for one that learnt pixel corners."""
    from benchmarks.release import mirror_offset_crops

    state = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    if label_offset is not None:
        state["config"]["train"]["label_offset_px"] = label_offset
    weights = tmp_path / "weights.pt"
    torch.save(state, weights)
    tracker = SiameseTracker(str(weights), num_threads=1, backend="torch", policy=SearchPolicy(mirror_average=False))
    template, _, _ = next(mirror_offset_crops(tracker.config, [SEED], frames=len(case.frames)))
    start = list(case.visible).index(True)
    tracker.init(case.frames[start], case.boxes[start])
    with torch.inference_mode():
        assert torch.allclose(tracker.network.template(template), tracker._template_features, atol=1e-5)
