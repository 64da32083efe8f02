"""Signing in with personal keys in a real browser: two reviewers, each with their own key,
and the protocol refusing the one who read a frame when they try to adjudicate it."""

from __future__ import annotations

import re

import pytest

from annotations.roster import ADJUDICATOR, Role
from annotations.store import Workspace
from app.ui.sign_in import MAX_FAILURES, sign_in_link
from tests.app.read_only import read_only
from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage
from tests.e2e.reviewers import SECRETS

# A reviewer's name is shown as written, never as markdown or HTML.
READER_A = "Dr <b>Ann</b> *Ames* [x](http://evil.example.com)"


def session_of(app, reviewer: str):
    return wait_until(
        lambda: next((s for s in list(app.sessions.values()) if s.reviewer == reviewer and s.state is not None), None),
        what=f"the session of {reviewer}",
    )


@pytest.fixture
def reader_a(workspace_dir):
    """Annotator A of the first demo case, also an adjudicator, on the roster with their own key;
    and a frame of that case where A and B disagree."""
    with Workspace.open(workspace_dir) as workspace:
        case = workspace.cases()[0].name
        _, secret = workspace.add_reviewer(READER_A, [Role("annotator_a", case), Role(ADJUDICATOR)])
        frame = next(s.frame for s in workspace.frame_states(case) if s.status == "disagreement")
    return {"secret": secret, "case": case, "frame": frame}


def test_two_reviewers_sign_in_with_their_own_keys_and_self_adjudication_is_refused(review_app, new_page, reader_a):
    app = review_app
    case, frame = reader_a["case"], reader_a["frame"]

    # Reader A follows the link with the key in it: one click, nothing typed.
    ann = ReviewPage(new_page(), sign_in_link(app.url, key=reader_a["secret"])).open()
    ann.button("Accept A").wait_for()
    assert "key=" not in ann.page.url and reader_a["secret"] not in ann.page.url  # out of the address bar
    ann_session = session_of(app, READER_A)
    # The name shows as plain text: no bold, no link, no HTML element made from it.
    ann.expect_text(READER_A)
    assert ann.page.locator("a[href='http://evil.example.com']").count() == 0
    assert ann.page.locator("b, strong, em").filter(has_text=re.compile(r"^(Ann|Ames)$")).count() == 0

    # Alice types her own key and presses Enter.
    alice = ReviewPage(new_page(), app.url).open()
    alice.button("Sign in").wait_for()
    field = alice.text_field("Personal key")
    field.fill(SECRETS["alice"])
    field.press("Enter")
    alice.button("Accept A").wait_for()
    alice_session = session_of(app, "alice")
    assert app.workspace.roles_on(READER_A, case) == {"annotator_a", "adjudicator"}
    assert ann_session.roles_on(case) == {"annotator_a", "adjudicator"}

    # A's case opens in reading mode (blind to B); to act as an adjudicator, A switches to Review.
    wait_until(lambda: ann_session.reading == "annotator_a", what="A reading their side")
    ann.pick_mode("Review")
    wait_until(lambda: ann_session.reading is None, what="A in Review mode")
    ann_session.go_to(frame)
    alice_session.go_to(frame)
    before = app.workspace.frame_state(case, frame)
    assert ann.button("Accept consensus").is_disabled()  # the button says no; the key asks the store
    ann.focus_canvas()
    ann.page.keyboard.press("c")
    ann.expect_text("Not saved:")
    ann.expect_text("made reading A of this frame and cannot accept the consensus of their own reading")
    assert ann.page.get_by_text("Saved: accept consensus").count() == 0
    after = app.workspace.frame_state(case, frame)
    assert (after.revision, after.decided_by) == (before.revision, None), "the store refused it"

    alice.click("Accept B")  # the readers disagree: the adjudicator takes one reader's box
    alice.expect_text(f"Saved: accept B, frame {frame}")
    state = app.workspace.frame_state(case, frame)
    assert (state.action, state.decided_by) == ("accept_b", "alice")

    # A reload signs in again with the key the browser remembered; Sign out forgets it.
    ann.page.reload()
    ann.button("Accept A").wait_for()
    ann.click("Sign out")
    ann.button("Sign in").wait_for()
    ann.page.reload()
    ann.button("Sign in").wait_for()
    assert ann.page.get_by_role("button", name="Accept A", exact=True).count() == 0


def test_wrong_keys_are_refused_and_then_rate_limited(review_app, new_page):
    app = review_app
    ui = ReviewPage(new_page(), app.url).open()
    ui.button("Sign in").wait_for()
    session = wait_until(lambda: next(iter(app.sessions.values()), None), what="the session")
    address = app.remote_address(session.client.client_id)
    for attempt in range(1, MAX_FAILURES + 1):
        ui.text_field("Personal key").fill(f"not-anyones-key-{attempt:04d}")
        ui.click("Sign in")
        wait_until(lambda: app.guard.failures(address) == attempt and not session.gate.busy,
                   what=f"failed attempt {attempt} answered")
        ui.expect_text("Wrong sign-in key.")
    ui.text_field("Personal key").fill(SECRETS["bob"])  # the right key, too late
    ui.click("Sign in")
    ui.expect_text("Too many failed sign-ins; try again in")
    assert session.reviewer is None and session.view is None
    assert ui.page.get_by_role("button", name="Accept A", exact=True).count() == 0


def test_a_decision_that_cannot_be_saved_says_so(review_app, new_page):
    app = review_app
    ui = ReviewPage(new_page(), app.url).open()
    ui.sign_in("carol")
    session = session_of(app, "carol")
    case = session.case
    frame = next(s.frame for s in app.workspace.frame_states(case) if s.status == "confirmed")  # readers agree
    session.go_to(frame)
    before = app.workspace.frame_state(case, frame)
    # The disk under the workspace turns read-only while the server runs.
    with read_only(app.workspace.folder / "tiptrack.sqlite-wal"), read_only(app.workspace.path):
        ui.click("Accept consensus")
        ui.expect_text("Not saved: cannot save to the workspace")
        assert ui.page.get_by_text("Saved: accept consensus").count() == 0
    assert app.workspace.frame_state(case, frame).revision == before.revision
    session.go_to(frame)
    ui.click("Accept consensus")
    ui.expect_text(f"Saved: accept consensus, frame {frame}")


def start_demo(folder, log):
    import subprocess
    import sys
    import time
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]
    with open(log, "w") as output:
        process = subprocess.Popen([sys.executable, "-m", "app", "demo", "--workspace", str(folder), "--cases", "1",
                                    "--frames", "8", "--port", "0"], cwd=repo, stdout=output, stderr=subprocess.STDOUT,
                                   text=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and process.poll() is None:
        match = re.search(r"^sign in[^:]*: (http://\S+)$", log.read_text(), re.MULTILINE)
        if match:
            return process, match.group(1)
        time.sleep(0.2)
    process.kill()
    raise AssertionError(f"the demo printed no sign-in link:\n{log.read_text()}")


def test_the_demo_signs_its_one_person_in_with_one_click(new_page, tmp_path):
    """One person on a laptop: `tiptrack demo` prints a link, the first time and every time after."""
    for run in ("first", "again"):
        process, link = start_demo(tmp_path / "demo", tmp_path / f"{run}.log")
        try:
            ui = ReviewPage(new_page(), link).open()
            ui.button("Accept A").wait_for()
            ui.expect_text("Reviewer ")
        finally:
            process.kill()
            process.wait(timeout=30)
    with Workspace.open(tmp_path / "demo") as workspace:
        assert len(workspace.reviewers()) == 1
    assert "shown once" in (tmp_path / "first.log").read_text()
    assert "this link works while this server runs" in (tmp_path / "again.log").read_text()
