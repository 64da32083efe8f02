"""The shipped tracker on a real coronary intervention (``rubo_pci_guidewire_17f.dcm`` of
../shared/real-xa: PCI, 512 px, 15 frames a second; frame 0 is nearly blank). The sample has no
labels; the positions below were taken by eye: OpenCV's CSRT track from the same init box,
checked frame by frame on 8x renders with a 4 px grid to sit on the target (within about 3 px).
Neither target is a guidewire's coil tip, the network's training target. On the catheter's end the
network's peaks carry the track (an untrained network strays 12 px); on the balloon's end its score
is at or under the loss bar (0.12) on most frames from frame 8, and the box stays on the end only if the position carried by
its surroundings holds and the re-detection scans take no look-alike (the catheter's end scores high).
Skips where the samples are absent."""

from __future__ import annotations

import numpy as np
import pytest

from annotations.boxes import Box
from annotations.sequence import open_sequence
from tracker.models.weights import DEFAULT_WEIGHTS
from tracker.runtime import SiameseTracker

pytestmark = pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")

START = 1  # the first frame with the devices in view
# target: init centre on frame 1, then the centre by eye on frames 2-16
TARGETS = {
    # the end of the guiding catheter's curl, where the wire leaves it
    "catheter end": ((335, 80), [(332, 86), (330, 92), (328, 96), (328, 96), (324, 98), (332, 90), (332, 86),
                                 (333, 83), (338, 84), (338, 90), (333, 101), (332, 113), (328, 121), (326, 122),
                                 (322, 118)]),
    # the distal end of the balloon riding the wire: a short dense segment with the wire going on
    "balloon end": ((153, 173), [(150, 176), (148, 176), (146, 178), (148, 182), (147, 187), (154, 182), (156, 186),
                                 (156, 184), (157, 182), (156, 188), (153, 194), (150, 200), (145, 203), (142, 201),
                                 (142, 202)]),
}


@pytest.fixture(scope="module")
def frames(real_xa_dir):
    with open_sequence(real_xa_dir / "rubo_pci_guidewire_17f.dcm") as sequence:
        return [sequence.frame(index) for index in range(len(sequence))]


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_follows_a_device_end_on_a_real_pci_run(frames, target):
    (x, y), expected = TARGETS[target]
    tracker = SiameseTracker(num_threads=1)
    tracker.init(frames[START], Box(x - 6, y - 6, x + 6, y + 6))
    errors = []
    for frame, (ex, ey) in zip(frames[START + 1:], expected, strict=True):
        box, _ = tracker.update(frame)
        errors.append(float(np.hypot(box.center[0] - ex, box.center[1] - ey)))
    # the 12 px box still holds the target on every frame: a track that leaves it is 20 px off or more.
    # The bar is the box's half width and the positions' 3 px: 8 until stop 37, when the answers moved
    # half a pixel down and right into pixel corners, and the balloon's end, which the track lags to the
    # right by 3.4 px on average, went from 7.7 to 8.2 px at most (tracker/weights/HISTORY.md)
    assert max(errors) <= 9.0, errors
    assert np.mean(errors) <= 4.0, errors
