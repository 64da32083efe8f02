"""When tracking is slower than a live source, the newest frame wins and drops are counted."""

from __future__ import annotations

import threading
import time

import numpy as np
import zmq

from annotations.boxes import Box
from app.stream.publisher import StreamPublisher
from app.stream.sources import CapturedFrame, LatestFrameSlot
from app.stream.subscriber import TipSubscriber
from tracker.base import Tracker


class SlowTracker(Tracker):
    """A stand-in for a heavy network: holds the last box and takes 30 ms per frame."""

    name = "slow"

    def init(self, frame, box):
        self.box = box

    def update(self, frame):
        time.sleep(0.03)
        return self.box, 0.9


class FastSource:
    """A live source producing 200 frames per second."""

    live = True

    def __init__(self, frames: int):
        self.frames = frames

    def __iter__(self):
        image = np.zeros((64, 64), np.uint8)
        for index in range(self.frames):
            time.sleep(0.005)
            yield CapturedFrame(index, time.time(), image, 0.0)


def test_latest_frame_slot_keeps_the_newest_and_counts_overwrites():
    slot = LatestFrameSlot()
    image = np.zeros((4, 4), np.uint8)
    for index in range(5):
        slot.put(CapturedFrame(index, 0.0, image, 0.0))
    assert slot.take().index == 4
    assert slot.dropped == 4
    assert slot.take(timeout=0.01) is None
    slot.close()
    try:
        slot.take()
    except EOFError:
        pass
    else:
        raise AssertionError("a closed, empty slot must raise EOFError")


def test_slow_tracker_drops_frames_and_never_queues(tmp_path):
    context = zmq.Context()
    address = f"ipc://{tmp_path}/tip.sock"
    publisher = StreamPublisher(FastSource(100), SlowTracker(), Box(10, 10, 22, 22), address, context=context)
    received = []
    subscriber = TipSubscriber(address, context=context)

    def listen():
        while True:
            message = subscriber.receive(timeout_ms=3000)
            if message is None:
                return
            received.append(message.frame)

    thread = threading.Thread(target=listen)
    assert publisher.wait_for_subscriber(10)
    thread.start()
    summary = publisher.run()
    thread.join()
    subscriber.close()
    context.term()
    assert summary["frames_dropped"] > 20
    assert summary["frames_published"] + summary["frames_dropped"] <= 100
    assert received == sorted(received) and len(set(received)) == len(received)
    assert received[-1] >= 90  # it kept up with the source instead of lagging behind a queue
