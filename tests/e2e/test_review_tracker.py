"""Propose uses the shipped Siamese tracker unless the reviewer picks another (remembered), says which
model made each proposal, and never mixes an earlier run's proposals with a new run's.

As found: Propose in the browser used NCC (11 of 17 proposals on p0 sat on the catheter's shaft,
unflagged) while ``tiptrack propose`` used the network; the choice went back to NCC after every
reload; old and new proposals mixed while Propose re-ran.
"""

from __future__ import annotations

import time

from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage, session_of


def pick_tracker(ui, name: str) -> None:
    ui.page.get_by_label("Tracker").click()
    ui.page.get_by_role("option", name=name, exact=True).click()


def test_the_shipped_tracker_by_default_named_on_each_proposal_and_runs_never_mix(review_app, new_page):
    app = review_app
    workspace = app.workspace
    page = new_page()
    ui = ReviewPage(page, app.url).open()
    ui.sign_in("pia")
    session = session_of(app, "pia")
    case = session.case
    page.get_by_role("tab", name="Tracker").click()
    assert session.propose.tracker.value == "siamese"

    # Another choice is remembered over a reload.
    pick_tracker(ui, "ncc")
    wait_until(lambda: session.propose.tracker.value == "ncc", what="the choice")
    page.wait_for_timeout(1000)
    ui.reload()  # signed in again with the key the browser keeps
    session = session_of(app, "pia")
    assert session.propose.tracker.value == "ncc"
    page.get_by_role("tab", name="Tracker").click()
    ui.click("Propose")
    ui.expect_text(f"proposal(s) for {case}", timeout=180_000)
    ncc = [s for s in workspace.frame_states(case) if s.proposal is not None]
    assert ncc and {s.proposal.model_version for s in ncc} == {"ncc"}
    ui.expect_text(f"Proposals in this case: {len(ncc)} by ncc.")
    session.go_to(ncc[0].frame)
    ui.expect_text("Proposal: ncc, confidence")

    # The network's run: the earlier run's proposals leave the view at once, the new ones arrive.
    pick_tracker(ui, "siamese")
    wait_until(lambda: session.propose.tracker.value == "siamese", what="the choice")
    ui.click("Propose")
    wait_until(lambda: case in app.runs, what="the run to start")
    headers = []
    while case in app.runs:
        headers.append(session.header.content)
        time.sleep(0.05)
    ui.expect_text(f"proposal(s) for {case}", timeout=180_000)
    during = [h for h in headers[5:] if "Proposal:" in h]  # after the run's start reached the view
    assert during and not any("Proposal: ncc" in h for h in during), during[:3]
    assert any("tracker running" in h or "provisional" in h for h in during)
    stored = {s.proposal.model_version for s in workspace.frame_states(case) if s.proposal is not None}
    assert len(stored) == 1 and stored.pop().startswith("siamese-light-")
    wait_until(lambda: "Proposal: siamese-light-" in session.header.content, what="the network's proposal shown")
    ui.expect_text("Proposal: siamese-light-")
