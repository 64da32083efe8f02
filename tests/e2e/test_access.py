"""With a token required, a browser sees nothing of the workspace until it enters it, then its key."""

from __future__ import annotations

from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage


def test_token_gate(workspace_dir, new_page):
    from app.ui.server import ReviewApp

    # Tests bind to loopback only; the token is forced, as on a non-loopback host.
    app = ReviewApp(workspace_dir, host="127.0.0.1", port=0, token="open-sesame-open-sesame")
    try:
        ui = ReviewPage(new_page(), app.url).open()
        ui.button("Enter").wait_for()
        session = wait_until(lambda: next(iter(app.sessions.values()), None), what="the session")
        assert ui.page.get_by_role("button", name="Sign in", exact=True).count() == 0
        assert ui.page.get_by_role("button", name="Accept A", exact=True).count() == 0
        assert session.view is None and session.case is None

        ui.text_field("Access token").fill("guess")
        ui.click("Enter")
        ui.expect_text("Wrong token.")
        assert session.view is None and session.reviewer is None

        ui.text_field("Access token").fill("open-sesame-open-sesame")
        ui.click("Enter")
        ui.sign_in("erin")
        wait_until(lambda: session.state is not None, what="the first frame")
        assert session.case == app.case_names()[0]
    finally:
        app.stop()
