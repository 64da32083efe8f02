"""Enter by-eye labels into a running review UI, as a reviewer does, with a real browser.

The labels of tests/data/real_xa were decided by eye on zoomed renders of each frame and
then entered here, through tiptrack's own review UI (``tiptrack serve``): sign in, pick the
case, type the frame number, drag the box on the image (or press "Tip not visible"), and
read back the box the UI says it saved. A box the UI saved more than ``--tolerance`` px
away from the intended one is corrected by dragging its corner handles, as a reviewer would.

    tiptrack import WS --sequence SRC --a EMPTY --b EMPTY --case NAME   # once per target
    tiptrack serve WS --port 8765 &
    python benchmarks/real_xa_labels/enter_labels.py --url http://127.0.0.1:8765/ \
        --plan PLAN.json --reviewer NAME --log entered.json
    tiptrack export WS --format labelme --out OUT

PLAN.json: ``{case: {frame: {"box": [x1, y1, x2, y2], "reason": "..."} | {"not_visible": true,
"reason": "..."}}}`` (frames as strings, 0-based). The browser is Debian's Chromium, launched
as the end-to-end tests launch it (tests/e2e/conftest.py).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from app.ui.frame_view import PANEL_FRACTION  # noqa: E402
from app.ui.pointer import CameraPose, fit_view, image_to_screen  # noqa: E402
from tests.e2e.conftest import CHROMIUM, CHROMIUM_ARGS, TIMEOUT_MS, VIEWPORT  # noqa: E402
from tests.e2e.review_page import ReviewPage  # noqa: E402

SAVED_BOX = re.compile(r"Saved: draw box, frame (\d+) \[([-0-9.]+), ([-0-9.]+), ([-0-9.]+), ([-0-9.]+)\]")
STRAIGHT = (1.0, 0.0, 0.0, 0.0)


def fitted_pose(page, width: int, height: int) -> CameraPose:
    """The straight-on view the UI fits a frame into, in the canvas's CSS pixels.

    The UI fits every frame left of its control panel (``app.ui.frame_view.FrameView.fit``);
    the same fit computed from the canvas size maps image points to mouse positions.
    """
    canvas = page.locator("canvas").first.bounding_box()
    view = fit_view(width, height, int(canvas["width"]), int(canvas["height"]), panel_fraction=PANEL_FRACTION)
    return CameraPose(position=view.position, wxyz=STRAIGHT, fov=view.fov,
                      canvas_width=int(canvas["width"]), canvas_height=int(canvas["height"]))


def screen_point(page, pose: CameraPose, x: float, y: float) -> tuple[float, float]:
    canvas = page.locator("canvas").first.bounding_box()
    sx, sy = image_to_screen(pose, x, y)
    return canvas["x"] + sx, canvas["y"] + sy


def drag(page, pose: CameraPose, start, end, steps: int = 12) -> None:
    x0, y0 = screen_point(page, pose, *start)
    x1, y1 = screen_point(page, pose, *end)
    mouse = page.mouse
    mouse.move(x0, y0)
    mouse.down()
    mouse.move(x1, y1, steps=steps)
    mouse.up()


def wait_status(page, pattern: re.Pattern, timeout: float = 60.0) -> re.Match:
    deadline = time.monotonic() + timeout
    while True:
        for text in page.locator("p").all_inner_texts():
            found = pattern.search(text)
            if found:
                return found
        if time.monotonic() > deadline:
            raise AssertionError(f"the UI never said {pattern.pattern!r}")
        time.sleep(0.1)


def choose_case(ui: ReviewPage, case: str) -> None:
    picker = ui.page.get_by_label("Case")
    if picker.input_value() != case:
        picker.click()
        ui.page.get_by_role("option", name=case, exact=True).click()
    ui.expect_text(f"case {case}")


def show_frame(ui: ReviewPage, case: str, frame: int, frames: int) -> None:
    ui.go_to_frame(frame)
    ui.page.get_by_text(re.compile(rf"case {re.escape(case)} \| frame {frame} of {frames - 1}")).first.wait_for()


def set_reason(ui: ReviewPage, reason: str) -> None:
    field = ui.text_field("Reason")
    if field.input_value() != reason:
        field.fill(reason)
        time.sleep(0.3)  # the field's value reaches the server on change


def saved_box(page, frame: int, before: str | None) -> list[float]:
    deadline = time.monotonic() + 60
    while True:
        for text in page.locator("p").all_inner_texts():
            found = SAVED_BOX.search(text)
            if found and int(found.group(1)) == frame and text != before:
                return [float(found.group(i)) for i in range(2, 6)]
        if time.monotonic() > deadline:
            raise AssertionError(f"no 'Saved: draw box' for frame {frame}")
        time.sleep(0.1)


def current_saved_text(page) -> str | None:
    for text in page.locator("p").all_inner_texts():
        if text.startswith("Saved:") or text.startswith("Not saved:"):
            return text
    return None


def enter_box(ui: ReviewPage, frame: int, box: list[float], size: tuple[int, int], tolerance: float) -> dict:
    page = ui.page
    pose = fitted_pose(page, *size)
    before = current_saved_text(page)
    drag(page, pose, box[:2], box[2:])
    got = saved_box(page, frame, before)
    tries = [got]
    for _ in range(3):
        error = max(abs(a - b) for a, b in zip(got, box))
        if error <= tolerance:
            break
        # Correct as a reviewer does: drag each corner handle from where it is to where it belongs.
        before = current_saved_text(page)
        drag(page, pose, got[:2], box[:2], steps=6)
        got = saved_box(page, frame, before)
        before = current_saved_text(page)
        drag(page, pose, got[2:], box[2:], steps=6)
        got = saved_box(page, frame, before)
        tries.append(got)
    return {"frame": frame, "intended": box, "saved": got, "drags": len(tries)}


def enter_not_visible(ui: ReviewPage, frame: int) -> dict:
    ui.click("Tip not visible")
    wait_status(ui.page, re.compile(rf"Saved: tip not visible, frame {frame}\b"))
    return {"frame": frame, "not_visible": True}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--url", required=True, help="the review UI served by tiptrack serve (on 127.0.0.1)")
    parser.add_argument("--plan", required=True, help="the labels to enter (see the module docstring)")
    parser.add_argument("--reviewer", required=True, help="the name signed in with (goes into every decision)")
    parser.add_argument("--sizes", required=True, help='JSON {case: [frames, width, height]}')
    parser.add_argument("--tolerance", type=float, default=0.1, help="px a saved corner may differ from the intended one")
    parser.add_argument("--log", help="write what the UI reported for every frame here")
    parser.add_argument("--screenshots", help="folder for one screenshot per case after its last frame")
    args = parser.parse_args(argv)
    plan = json.loads(Path(args.plan).read_text())
    sizes = json.loads(Path(args.sizes).read_text())
    from playwright.sync_api import sync_playwright

    report = {}
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        context = browser.new_context(viewport=VIEWPORT)
        context.set_default_timeout(TIMEOUT_MS)
        ui = ReviewPage(context.new_page(), args.url).open()
        ui.sign_in(args.reviewer)
        time.sleep(1.0)
        ui.dismiss_notifications()  # the "software WebGL" notice covers the image's top-left corner
        for case, frames in plan.items():
            count, width, height = sizes[case]
            choose_case(ui, case)
            entered = []
            for key in sorted(frames, key=int):
                frame, item = int(key), frames[key]
                show_frame(ui, case, frame, count)
                set_reason(ui, item.get("reason", ""))
                if item.get("not_visible"):
                    entered.append(enter_not_visible(ui, frame))
                else:
                    entered.append(enter_box(ui, frame, item["box"], (width, height), args.tolerance))
                print(case, entered[-1], flush=True)
                report[case] = entered
                if args.log:  # written after every frame: a long run stopped half-way keeps its record
                    Path(args.log).write_text(json.dumps(report, indent=1))
            if args.screenshots:
                Path(args.screenshots).mkdir(parents=True, exist_ok=True)
                ui.page.screenshot(path=str(Path(args.screenshots) / f"{case}.png"))
        browser.close()
    worst = max((max(abs(a - b) for a, b in zip(e["saved"], e["intended"])) for rows in report.values()
                 for e in rows if "saved" in e), default=0.0)
    print(f"entered {sum(len(r) for r in report.values())} frames; worst saved-vs-intended corner {worst:.2f} px")
    return 0 if worst <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
