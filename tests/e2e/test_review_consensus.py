"""Accept consensus only where the readers agree; where they disagree, the inset and the handles
are on the readers' boxes, both in view.

As found (demo case_000 frame 32: A on the tip, B on the catheter 25 px away): Accept consensus
saved the midpoint, on empty background, as adjudicated, with no warning, and the inset and the
handles were centred on that midpoint, showing neither reader's box.
"""

from __future__ import annotations

import numpy as np
import pytest

from annotations.errors import BadInputError
from app.ui.inset import BOX_STYLES, INSET_SIZE
from tests.e2e.review_page import ReviewPage, session_of


def test_the_consensus_of_readers_who_disagree_is_refused_and_both_are_shown(review_app, new_page):
    app = review_app
    workspace = app.workspace
    ui = ReviewPage(new_page(), app.url).open()
    ui.sign_in("olga")
    session = session_of(app, "olga")
    case = session.case
    apart = max((s for s in workspace.frame_states(case) if s.protocol_status == "disagreement"),
                key=lambda s: s.center_distance_px)
    distance, unit = ((apart.center_distance_mm, "mm") if session.info.pixel_spacing_mm
                      else (apart.center_distance_px, "px"))
    ui.go_to_frame(apart.frame)
    ui.expect_text(f"frame {apart.frame} of")

    button = ui.button("Accept consensus")
    assert button.is_disabled()
    ui.focus_canvas()
    ui.page.keyboard.press("c")
    ui.expect_text(f"Not saved: annotators A and B disagree: centres {distance:.1f} {unit} apart (at most")
    assert workspace.frame_state(case, apart.frame).decided_by is None
    with pytest.raises(BadInputError, match="disagree"):  # the store refuses it too, not only the button
        workspace.decide(case, apart.frame, "olga", "accept_consensus")

    # Handles on both readers' boxes, no consensus box; the inset shows both in their colours.
    assert session.view._editable == [apart.a, apart.b]
    assert "consensus" not in session.view._outlines or not session.view._outlines["consensus"].visible
    inset = np.asarray(session.review.inset.image)[:, :INSET_SIZE]
    for kind in ("a", "b"):
        colour = np.array(BOX_STYLES[kind][0])
        assert (np.abs(inset.astype(int) - colour).sum(axis=2) < 60).sum() > 20, f"{kind}'s box in the inset"

    # Where the readers agree, the consensus is taken.
    agreed = next(s for s in workspace.frame_states(case) if s.status == "confirmed")
    ui.go_to_frame(agreed.frame)
    ui.expect_text(f"frame {agreed.frame} of")
    assert not ui.button("Accept consensus").is_disabled()
    ui.click("Accept consensus")
    ui.expect_text(f"Saved: accept consensus, frame {agreed.frame}")
    assert workspace.frame_state(case, agreed.frame).box == agreed.consensus
