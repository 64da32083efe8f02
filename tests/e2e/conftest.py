"""Browser tests of the review UI: headless Chromium (Debian's, at /usr/bin/chromium) driven by Playwright.

Software WebGL is slow, so tests wait on the store's state or on text in the page,
with generous timeouts, rather than sleeping.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--use-gl=angle", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
VIEWPORT = {"width": 1280, "height": 800}
TIMEOUT_MS = 60_000

BROWSER_TEST_FILES = {"test_access.py", "test_crash_restart.py", "test_sign_in.py", "test_real_run_session.py"}


def is_browser_test(name: str) -> bool:
    return name in BROWSER_TEST_FILES or name.startswith("test_review")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if is_browser_test(Path(str(item.fspath)).name):
            item.add_marker(pytest.mark.browser)
            if not CHROMIUM.exists():
                item.add_marker(pytest.mark.skip(reason=f"Chromium is not installed at {CHROMIUM} (make browser)"))


@pytest.fixture(scope="session")
def demo_template(tmp_path_factory) -> Path:
    """A small demo workspace (2 synthetic cases x 16 frames of 256 px), built once per test run,
    with the test reviewers (tests/e2e/reviewers.py) on its roster."""
    from app.commands.demo import build_demo_workspace
    from tests.e2e.reviewers import add_test_reviewers

    folder = tmp_path_factory.mktemp("demo-template") / "workspace"
    build_demo_workspace(folder, cases=2, frames=16, size=256)
    add_test_reviewers(folder)
    return folder


@pytest.fixture
def workspace_dir(demo_template, tmp_path) -> Path:
    """A fresh copy of the demo workspace for one test (the sources it refers to are shared, read-only)."""
    folder = tmp_path / "workspace"
    shutil.copytree(demo_template, folder, ignore=shutil.ignore_patterns("sources"))
    return folder


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        instance = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield instance
        instance.close()


@pytest.fixture
def review_app(workspace_dir):
    from app.ui.server import ReviewApp

    app = ReviewApp(workspace_dir, host="127.0.0.1", port=0)
    yield app
    app.stop()


@pytest.fixture
def new_page(browser):
    contexts = []

    def make():
        context = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
        context.set_default_timeout(TIMEOUT_MS)
        contexts.append(context)
        return context.new_page()

    yield make
    for context in contexts:
        context.close()


def wait_until(predicate, timeout: float = 60.0, interval: float = 0.1, what: str = "condition"):
    """Poll ``predicate`` until it returns something truthy (returned), or fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(interval)


@pytest.fixture
def unread_app(workspace_dir, tmp_path):
    """The demo workspace plus case ``unread``: the first demo run with two empty annotator folders and
    reviewer-drawn boxes (the tip as A saw it) on its first, middle and last frames, as a team starting
    from raw runs would have it before Propose."""
    from annotations.store import Workspace
    from app.ui.server import ReviewApp

    with Workspace.open(workspace_dir) as workspace:
        first = workspace.cases()[0]
        states = workspace.frame_states(first.name)
        folders = [tmp_path / "unread_a", tmp_path / "unread_b"]
        for folder in folders:
            folder.mkdir()
        workspace.import_case("unread", first.sequence_path, *folders, annotator_a="ann_a", annotator_b="ann_b")
        for frame in (0, first.frames // 2, first.frames - 1):
            tip = next(box for box in (states[frame].a, states[frame].b, states[frame].box) if box is not None)
            workspace.decide("unread", frame, "erin", "draw", box=tip)
    app = ReviewApp(workspace_dir, host="127.0.0.1", port=0)
    yield app
    app.stop()
