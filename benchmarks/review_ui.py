"""Server-side step time of the review UI: ``python -m benchmarks.review_ui``.

Builds synthetic runs of each size, serves them, connects two reviewers in headless
Chromium (so that every message really goes out, and live updates are on: the workspace
watcher runs and the second reviewer is told of every decision of the first), and times
``ClientSession.go_to`` for the next frame: store reads (state, refusals), frame from the
encode-ahead cache (or encoded on demand), image, boxes, handles, inset, buttons, timeline
and header queued for the browser. Prints a table of p50/p95 per size for stepping at the
run's frame rate (frames encoded ahead), for stepping with the JPEG cache disabled (every
frame encoded on demand; decoded frames stay cached), and for a decision on each frame
(written to the store, the other reviewer told), as wall time and as the acting thread's
CPU time.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

CHROMIUM_ARGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--use-gl=angle",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
]


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    index = min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))
    return ordered[index]


def time_steps(session, frames: int, pace_s: float) -> tuple[list[float], list[float]]:
    """Wall time and this thread's CPU time of each step, in ms (CPU time leaves out waiting for a
    core, which dominates wall time on a loaded machine)."""
    wall, cpu = [], []
    session.go_to(0)
    for frame in range(1, frames):
        started, started_cpu = time.perf_counter(), time.thread_time()
        session.go_to(frame)
        wall.append((time.perf_counter() - started) * 1000.0)
        cpu.append((time.thread_time() - started_cpu) * 1000.0)
        time.sleep(pace_s)
    return wall, cpu


def time_decisions(session, frames: int, pace_s: float) -> tuple[list[float], list[float]]:
    """A "tip not visible" decision on each frame, as the reviewer's key would make it."""
    wall, cpu = [], []
    for frame in range(frames):
        session.go_to(frame)
        started, started_cpu = time.perf_counter(), time.thread_time()
        session.decide("not_visible")
        wall.append((time.perf_counter() - started) * 1000.0)
        cpu.append((time.thread_time() - started_cpu) * 1000.0)
        time.sleep(pace_s)
    return wall, cpu


def sign_in(browser, url: str, key: str):
    """A browser signed in with a reviewer's personal key, showing the first frame."""
    from app.ui.sign_in import KEY_BUTTON, KEY_FIELD

    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(url)
    page.get_by_role("button", name=KEY_BUTTON, exact=True).wait_for(timeout=60_000)
    row = page.locator("div.mantine-Flex-root", has=page.locator(f"label:text-is('{KEY_FIELD}')"))
    row.locator("input:not([type=hidden])").first.fill(key)
    page.get_by_role("button", name=KEY_BUTTON, exact=True).click()
    page.get_by_role("button", name="Accept A", exact=True).wait_for(timeout=60_000)
    return page


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.review_ui", description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[512, 1024], help="frame sizes in px (default 512 1024)")
    parser.add_argument("--frames", type=int, default=40, help="frames per run (default 40)")
    parser.add_argument("--pace-ms", type=float, default=66.7, help="time between steps in ms (default 66.7: 15 fps)")
    parser.add_argument("--chromium", default="/usr/bin/chromium", help="browser to connect (default /usr/bin/chromium)")
    args = parser.parse_args(argv)

    from playwright.sync_api import sync_playwright

    from annotations.roster import ADJUDICATOR, REVIEWER, Role
    from annotations.store import Workspace
    from annotations.synthetic import generate_dataset
    from app.ui.server import ReviewApp

    rows = []
    with tempfile.TemporaryDirectory(prefix="tiptrack-bench-") as tmp, sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
        for size in args.sizes:
            folder = Path(tmp) / f"ws{size}"
            index = generate_dataset(folder / "sources", cases=1, frames=args.frames, seed=size, size=size)
            case_dir = folder / "sources" / index["cases"][0]["path"]
            with Workspace.open(folder, create=True) as workspace:
                workspace.import_case("bench", case_dir / "run.dcm", case_dir / "annotator_a", case_dir / "annotator_b")
                roles = [Role(REVIEWER), Role(ADJUDICATOR)]
                keys = {name: workspace.add_reviewer(name, roles, added_by="bench")[1] for name in ("bench", "watcher")}
            app = ReviewApp(folder, host="127.0.0.1", port=0)
            try:
                pages = [sign_in(browser, app.url, keys[name]) for name in ("bench", "watcher")]
                session = next(s for s in app.sessions.values() if s.reviewer == "bench" and s.state is not None)
                ahead = time_steps(session, args.frames, args.pace_ms / 1000.0)
                source = app.frames("bench")
                ahead_behind, cache = (source.ahead, source.behind), source._jpeg
                source.ahead = source.behind = 0
                source._jpeg = type(source._jpeg)(0)  # no cache: every step encodes its frame
                on_demand = time_steps(session, args.frames, args.pace_ms / 1000.0)
                (source.ahead, source.behind), source._jpeg = ahead_behind, cache
                deciding = time_decisions(session, args.frames, args.pace_ms / 1000.0)
                for page in pages:
                    page.close()
            finally:
                app.stop()
            for mode, (wall, cpu) in (("encoded ahead", ahead), ("on demand", on_demand), ("deciding", deciding)):
                rows.append((size, mode, len(wall), statistics.median(wall), percentile(wall, 95), max(wall),
                             statistics.median(cpu), percentile(cpu, 95)))
        browser.close()

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"server-side step time, live updates on (two reviewers), {os.cpu_count()} CPUs, load average {load:.1f}")
    print(f"{'size':>6}  {'frames':<14} {'steps':>5}  {'p50 ms':>7}  {'p95 ms':>7}  {'max ms':>7}  {'cpu p50':>7}  {'cpu p95':>7}")
    for size, mode, count, p50, p95, worst, cpu50, cpu95 in rows:
        print(f"{size:>6}  {mode:<14} {count:>5}  {p50:>7.2f}  {p95:>7.2f}  {worst:>7.2f}  {cpu50:>7.2f}  {cpu95:>7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
