"""The network averaged with its mirror image: the two passes line up, the mean is mirror-symmetric,
and the tracker follows a run with it in either backend."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from annotations.synthetic import generate_case
from tracker.models.fuse import fuse_batchnorm
from tracker.models.mirror import MirrorAverage
from tracker.models.siamese import decode
from tracker.models.weights import DEFAULT_WEIGHTS, load_weights
from tracker.runtime import SiameseTracker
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


def _crops(case, network, index, shift=(9.0, -6.0)):
    """The template at the first frame's tip and a search crop whose centre misses the tip by ``shift``,
    as the tracker cuts them."""
    config = network.config
    tip = case.boxes[0].center
    template = warp_crop(case.frames[0], crop_transform(tip, config.template_size), config.template_size)
    center = case.boxes[index].center
    matrix = crop_transform((round(center[0] + shift[0]), round(center[1] + shift[1])), 96)
    search = warp_crop(case.frames[index], matrix, 96)
    as_tensor = lambda crop: torch.from_numpy(crop)[None, None]  # noqa: E731
    return as_tensor(template), as_tensor(search), matrix


def _peak(maps, stride):
    cells = {key: value[0].numpy() for key, value in decode(maps, stride).items()}
    row, col = np.unravel_index(int(np.argmax(cells["score"])), cells["score"].shape)
    return float(cells["cx"][row, col]), float(cells["cy"][row, col])


def test_the_mirrored_pass_lines_up_with_the_plain_one(case, network):
    mirrored = MirrorAverage(network)
    visible = [i for i, v in enumerate(case.visible) if v and i > 0][:5]
    with torch.inference_mode():
        for index in visible:
            template, search, matrix = _crops(case, network, index)
            plain = _peak(network.track(network.template(template), search), network.stride)
            mean = _peak(mirrored.track(mirrored.template(template), search), network.stride)
            # A map one cell out of line would put the mean's peak 4 px (a stride) off the plain one's.
            assert np.hypot(mean[0] - plain[0], mean[1] - plain[1]) < 1.5
            tip = case.boxes[index].center
            truth = (tip[0] + matrix[0, 2], tip[1] + matrix[1, 2])
            assert np.hypot(mean[0] - truth[0], mean[1] - truth[1]) < 3.0


def test_a_mirrored_crop_gets_the_mirrored_answer(case, network):
    mirrored = MirrorAverage(network)
    template, search, _ = _crops(case, network, 5)
    with torch.inference_mode():
        maps = mirrored.track(mirrored.template(template), search)
        flipped = mirrored.track(mirrored.template(torch.flip(template, dims=(-1,))), torch.flip(search, dims=(-1,)))
    for key, value in maps.items():
        if key == "features":  # the crop's own features, not averaged
            continue
        back = torch.flip(flipped[key], dims=(-1,))[..., :-1]  # cell 24 - j holds what cell j holds mirrored
        if key == "offset":
            back = torch.cat([-back[:, :1], back[:, 1:]], dim=1)
        # The first column has no mirror partner (it keeps the plain map); every other one is symmetric.
        assert torch.allclose(value[..., 1:], back, atol=1e-4), key


@pytest.mark.parametrize("backend", ["onnxruntime", "torch"])
def test_the_tracker_follows_a_run_with_the_mirror_average(case, backend):
    tracker = SiameseTracker(num_threads=1, settings={"mirror_average": True}, backend=backend)
    start = list(case.visible).index(True)
    tracker.init(case.frames[start], case.boxes[start])
    errors = []
    for frame, box, seen in zip(case.frames[start + 1:], case.boxes[start + 1:], case.visible[start + 1:]):
        answer, _ = tracker.update(frame)
        if seen:
            errors.append(answer.center_distance(box))
    assert len(errors) >= 10 and np.mean(errors) < 3.0 and np.mean(np.asarray(errors) > 5) < 0.1


def test_the_mirrored_network_hands_on_the_crops_own_features(case, network):
    """The case filter (tracker/case_filter.py) reads the search crop's features as they are."""
    mirrored = MirrorAverage(network)
    template, search, _ = _crops(case, network, 5)
    with torch.inference_mode():
        maps = mirrored.track(mirrored.template(template), search)
        torch.testing.assert_close(maps["features"], network.features(search))
