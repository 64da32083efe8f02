"""Capture docs/review-ui.png from the real review UI in headless Chromium.

    python docs/make_screenshot.py [--out docs/review-ui.png] [--chromium /usr/bin/chromium]

Builds a small demo workspace (synthetic runs, two simulated annotators), runs the tracker's
proposals on it, serves it, signs a reviewer in from Chromium (Playwright, with the flags the
browser tests use), steps to the first flagged frame and saves the page.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--use-gl=angle", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
VIEWPORT = {"width": 1280, "height": 800}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "docs" / "review-ui.png"), help="PNG to write (default docs/review-ui.png)")
    parser.add_argument("--chromium", default="/usr/bin/chromium", help="browser (default /usr/bin/chromium)")
    args = parser.parse_args(argv)

    from playwright.sync_api import sync_playwright

    from annotations.roster import ADJUDICATOR, REVIEWER, Role
    from annotations.store import Workspace
    from app.commands.demo import build_demo_workspace
    from app.cli import main as tiptrack
    from app.ui.server import ReviewApp
    from app.ui.sign_in import KEY_BUTTON, KEY_FIELD

    with tempfile.TemporaryDirectory(prefix="tiptrack-screenshot-") as tmp:
        folder = build_demo_workspace(Path(tmp) / "workspace", cases=1, frames=30)
        if tiptrack(["propose", str(folder)]) != 0:
            raise SystemExit("tiptrack propose failed")
        with Workspace.open(folder) as workspace:
            case = workspace.cases()[0].name
            _, key = workspace.add_reviewer("reviewer", [Role(REVIEWER), Role(ADJUDICATOR)], added_by="screenshot")
        app = ReviewApp(folder, host="127.0.0.1", port=0)
        try:
            with sync_playwright() as playwright:
                browser = playwright.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
                page = browser.new_page(viewport=VIEWPORT)
                page.set_default_timeout(60_000)
                page.goto(app.url)
                page.get_by_role("button", name=KEY_BUTTON, exact=True).wait_for()
                row = page.locator("div.mantine-Flex-root", has=page.locator(f"label:text-is('{KEY_FIELD}')"))
                row.locator("input:not([type=hidden])").first.fill(key)
                page.get_by_role("button", name=KEY_BUTTON, exact=True).click()
                page.get_by_role("button", name="Accept A", exact=True).wait_for()
                page.get_by_role("button", name="Next flagged", exact=True).click()  # both readers' boxes, flags
                page.evaluate("document.activeElement && document.activeElement.blur && document.activeElement.blur()")
                page.evaluate("document.querySelectorAll('*').forEach(e => { if (e.scrollTop) e.scrollTop = 0; })")
                # viser warns that WebGL runs in software, which is this headless browser's doing, not the UI's.
                page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
                time.sleep(4.0)  # software WebGL: let the frame, boxes and inset draw
                page.screenshot(path=args.out)
                browser.close()
        finally:
            app.stop()
    print(f"review UI, the first flagged frame of {case} -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
