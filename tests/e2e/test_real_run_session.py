"""The real-run session, in the browser: the clinical run p0 (../shared/real-xa/vukicevic_clinical) from
two empty annotator folders, boxes drawn on frames 0, 18 and 36, Propose, accept, export.

The run has no labels. The catheter's end positions below were taken by eye: the shipped network's
track from frame 0's box (49,112,61,124), checked frame by frame on 2x crops to sit on the guiding
catheter's end at the ostium (within about 3 px). As found, the browser's Propose used NCC there:
11 of 17 proposals sat on the catheter's shaft at confidence 0.86-0.91, unflagged; and each of the
34 proposals needed its own keystroke. Skips where the real samples are absent.
"""

from __future__ import annotations

import json
import math
import zipfile

from annotations.boxes import Box
from annotations.roster import ADJUDICATOR, REVIEWER, Role
from annotations.store import Workspace
from app.ui.actions import review_queue
from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage, session_of, settled_pose

CATHETER_END = [
    (55, 118), (34, 118), (32, 118), (39, 118), (53, 115), (63, 116), (71, 116), (81, 120), (83, 123), (69, 122),
    (60, 122), (58, 120), (59, 119), (56, 117), (35, 114), (31, 116), (34, 117), (51, 113), (60, 115), (72, 116),
    (81, 122), (85, 125), (73, 127), (64, 128), (63, 127), (66, 127), (67, 127), (48, 124), (43, 127), (49, 130),
    (63, 127), (77, 129), (89, 132), (98, 135), (106, 138), (98, 138), (87, 138),
]
DRAWN = (0, 18, 36)
OFF_THE_END_PX = 8.0  # past the 12 px box's half width and the positions' 3 px; the shaft lies 30-80 px away
TRACKER_FLAGS = {"low_confidence", "tracker_deviation", "forward_backward_disagreement"}


class CountingKeyboard:
    """The reviewer's key presses, counted."""

    def __init__(self, page):
        self.page, self.presses = page, 0

    def press(self, key: str) -> None:
        self.presses += 1
        self.page.keyboard.press(key)


def test_p0_from_empty_folders_in_under_20_key_presses_on_the_catheters_end(real_xa_dir, tmp_path, new_page):
    from app.ui.server import ReviewApp

    run = real_xa_dir / "vukicevic_clinical" / "p0"
    folders = [tmp_path / "annotator_a", tmp_path / "annotator_b"]
    for folder in folders:
        folder.mkdir()
    with Workspace.open(tmp_path / "workspace", create=True) as workspace:
        workspace.import_case("p0", run, *folders, annotator_a="reader_a", annotator_b="reader_b")
        _, key = workspace.add_reviewer("dr_vale", [Role(REVIEWER), Role(ADJUDICATOR)], added_by="tests")
    app = ReviewApp(tmp_path / "workspace", host="127.0.0.1", port=0)
    try:
        workspace = app.workspace
        page = new_page()
        ui = ReviewPage(page, app.url).open()
        ui.sign_in("dr_vale", key)
        session = session_of(app, "dr_vale")
        assert session.info.frames == len(CATHETER_END)

        # Boxes on three frames, drawn on the image.
        for frame in DRAWN:
            ui.go_to_frame(frame)
            ui.expect_text(f"frame {frame} of")
            pose = settled_pose(session)
            x, y = CATHETER_END[frame]
            ui.drag_image(pose, (x - 6, y - 6), (x + 6, y + 6))
            ui.expect_text(f"Saved: draw box, frame {frame}")
            assert workspace.frame_state("p0", frame).box.center_distance(Box.from_center(x, y, 12)) < 1.0

        # Propose, with the tracker the UI picks by itself.
        page.get_by_role("tab", name="Tracker").click()
        assert session.propose.tracker.value == "siamese"
        ui.click("Propose")
        ui.expect_text("Stored 34 proposal(s) for p0", timeout=300_000)
        page.get_by_role("tab", name="Review").click()
        proposals = {s.frame: s.proposal for s in workspace.frame_states("p0") if s.proposal is not None}
        assert len(proposals) == 34 and all(p.model_version.startswith("siamese-light-") for p in proposals.values())
        off = {frame: round(math.dist(p.box.center, CATHETER_END[frame]), 1) for frame, p in proposals.items()
               if math.dist(p.box.center, CATHETER_END[frame]) > OFF_THE_END_PX}
        assert not off, f"proposals off the catheter's end (frame: px): {off}"

        # Accept: play the run through, take each tracker-flagged frame on its own, then the stretch at once.
        keys = CountingKeyboard(page)
        ui.focus_canvas()
        keys.press("Home")
        keys.press(" ")
        wait_until(lambda: len(session.stretch.seen) == session.info.frames and not session.playing,
                   timeout=120, what="the run played through")
        while True:
            states = workspace.frame_states("p0")
            doubted = [f for f in review_queue(states) if TRACKER_FLAGS & set(states[f].flags)]
            if not doubted:
                break
            keys.press("n")
            wait_until(lambda: session.frame == doubted[0], what=f"flagged frame {doubted[0]}")
            keys.press("p")
            ui.expect_text(f"Saved: accept proposal, frame {doubted[0]}")
        keys.press("Shift+P")
        ui.expect_text("Accept the tracker's proposals on")
        keys.press("Shift+P")
        ui.expect_text("Saved: accept proposal on")
        states = workspace.frame_states("p0")
        assert all(s.status == "adjudicated" for s in states), [s.frame for s in states if s.status != "adjudicated"]
        assert keys.presses < 20, f"{keys.presses} key presses for the 34 proposals"
        ui.expect_text("0 flagged left")

        # Export, and receive every frame's label.
        page.get_by_role("tab", name="Export").click()
        with page.expect_download(timeout=180_000) as download_info:
            ui.click("Export")
        path = tmp_path / download_info.value.suggested_filename
        download_info.value.save_as(path)
        with zipfile.ZipFile(path) as archive:  # COCO: one annotations file per split
            splits = [json.loads(archive.read(name)) for name in archive.namelist()
                      if "/annotations/" in name and name.endswith(".json")]
        assert sum(len(split["annotations"]) for split in splits) == len(CATHETER_END)
    finally:
        app.stop()
