"""The real-run session, in the browser: the clinical run p0 (../shared/real-xa/vukicevic_clinical) from
two empty annotator folders, boxes drawn on frames 0, 18 and 36 where the by-eye labels of
tests/data/real_xa put the guiding catheter's end, Propose, then every proposal accepted where it
sits on the end and corrected where it does not, and the export holds the labels.

On p0 the tracker leaves the faint catheter end at the ostium for the catheter's bright bend
20-30 px away (docs/tracker.md): the reviewer corrects those frames, which is what the review
queue is for. Skips where the real samples are absent.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

from annotations.labelme_io import read_annotator_folder
from annotations.roster import ADJUDICATOR, REVIEWER, Role
from annotations.store import Workspace
from tests.e2e.review_page import ReviewPage, session_of, settled_pose

LABELS = Path(__file__).resolve().parents[1] / "data" / "real_xa" / "p0_guiding_catheter_end"
DRAWN = (0, 18, 36)
ON_THE_END_PX = 4.0  # a proposal this close to the label is accepted as it is


def test_p0_from_empty_folders_to_an_export_of_the_catheters_end(real_xa_dir, tmp_path, new_page):
    from app.ui.server import ReviewApp

    run = real_xa_dir / "vukicevic_clinical" / "p0"
    labels = read_annotator_folder(LABELS, frames=37, height=512, width=512).readings
    end = {frame: reading.box for frame, reading in labels.items()}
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
        assert session.info.frames == len(end)
        # The browser's software-WebGL notice covers the frame's top left, where p0's end lies: closed, as a reader would.
        notice = page.locator(".mantine-Notification-root", has_text="WebGL")
        if notice.count():
            notice.locator("button").first.click()

        def draw(frame: int) -> None:
            ui.go_to_frame(frame)
            ui.expect_text(f"frame {frame} of")
            x1, y1, x2, y2 = end[frame].as_list()
            corners = [((x1, y1), (x2, y2)), ((x2, y2), (x1, y1)), ((x1, y2), (x2, y1)), ((x2, y1), (x1, y2))]
            shown = workspace.frame_state("p0", frame).proposal
            if shown is not None:  # start outside the proposal's box: a drag inside it would move it
                corners.sort(key=lambda pair: -math.dist(pair[0], shown.box.center))
            ui.drag_image(settled_pose(session), *corners[0])
            ui.expect_text(f"Saved: draw box, frame {frame}")
            assert workspace.frame_state("p0", frame).box.center_distance(end[frame]) < 1.0

        for frame in DRAWN:
            draw(frame)

        # Propose, with the tracker the UI picks by itself.
        page.get_by_role("tab", name="Tracker").click()
        assert session.propose.tracker.value == "siamese"
        ui.click("Propose")
        ui.expect_text("proposal(s) for p0", timeout=300_000)
        page.get_by_role("tab", name="Review").click()
        proposals = {s.frame: s.proposal for s in workspace.frame_states("p0") if s.proposal is not None}
        assert all(p.model_version.startswith("siamese-light-") for p in proposals.values())
        assert set(proposals) >= set(range(len(end))) - set(DRAWN)  # a proposal on every frame not drawn
        proposals = {frame: p for frame, p in proposals.items() if frame not in DRAWN}

        # Each proposal: accepted where it sits on the end, moved onto it where it is near, the end drawn elsewhere.
        for frame, proposal in sorted(proposals.items()):
            if math.dist(proposal.box.center, end[frame].center) <= ON_THE_END_PX:
                ui.go_to_frame(frame)
                ui.expect_text(f"frame {frame} of")
                ui.focus_canvas()
                page.keyboard.press("p")
                ui.expect_text(f"Saved: accept proposal, frame {frame}")
            elif all(abs(a - b) < 16 for a, b in zip(proposal.box.center, end[frame].center)):
                # the proposal's box lies over the end's: moved onto it by its centre, as a reader would
                ui.go_to_frame(frame)
                ui.expect_text(f"frame {frame} of")
                ui.drag_image(settled_pose(session), proposal.box.center, end[frame].center)
                ui.expect_text(f"Saved: move box, frame {frame}")
                assert workspace.frame_state("p0", frame).box.center_distance(end[frame]) < 1.0
            else:
                draw(frame)
        states = workspace.frame_states("p0")
        assert all(s.status == "adjudicated" for s in states), [s.frame for s in states if s.status != "adjudicated"]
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
        boxes = [annotation["bbox"] for split in splits for annotation in split["annotations"]]
        assert len(boxes) == len(end)
        centres = [(x + w / 2, y + h / 2) for x, y, w, h in boxes]
        nearest = [round(min(math.dist(box.center, c) for c in centres), 1) for box in end.values()]
        assert max(nearest) <= ON_THE_END_PX, nearest  # drawn within 1 px, accepted within 4 px
    finally:
        app.stop()
