"""The lines at the top of the panel: who, which case and frame, the frame's state, its proposal.

HTML lines with every name escaped (``app.ui.plain_text``): reviewer and case names are shown
exactly as written, never as markup.
"""

from __future__ import annotations

from annotations.boxes import Box
from app.ui.plain_text import html_lines, html_text, name_html


def box_text(box: Box) -> str:
    return "[" + ", ".join(f"{v:.1f}" for v in box.as_list()) + "]"


def proposal_text(proposal, running) -> str:
    """Which tracker and model made the proposal shown, and how sure it was (escaped HTML)."""
    if running is not None:
        model = html_text(running.describe())
        if proposal is None:
            return f"Proposal: tracker running ({model}); the earlier proposals are hidden until it ends"
        return f"Proposal: <b>provisional</b>, {model} still running, confidence {proposal.confidence:.2f}"
    if proposal is None:
        return "Proposal: none"
    flags = f", flagged {html_text(', '.join(proposal.flags))}" if proposal.flags else ""
    return f"Proposal: {html_text(proposal.model_version)}, confidence {proposal.confidence:.2f}{flags}"


def header_html(reviewer: str, case: str, frame: int, last: int, state, proposal, running, flagged_left: int) -> str:
    decided = f" by {name_html(state.decided_by)}" if state.decided_by else ""
    if not state.visible:
        label = "tip not visible"
    else:
        label = "none" if state.box is None else box_text(state.box)
    # A decision settles the frame's flags; they leave the list (they come back if the readings change).
    open_flags = ", ".join(state.flags) if state.severity > 0 and state.flags else "none"
    return html_lines(
        f"Reviewer <b>{name_html(reviewer)}</b> | case <b>{html_text(case)}</b> | frame <b>{frame}</b> of {last} | "
        f"<b>{flagged_left}</b> flagged left",
        f"Status: <b>{html_text(state.status)}</b>{decided} | label: {label} | open flags: {html_text(open_flags)}",
        proposal_text(proposal, running),
    )
