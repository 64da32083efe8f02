"""The lines at the top of the panel: who, which case and frame, the frame's state, its proposal."""

from __future__ import annotations

from annotations.boxes import Box


def box_text(box: Box) -> str:
    return "[" + ", ".join(f"{v:.1f}" for v in box.as_list()) + "]"


def proposal_text(proposal, running) -> str:
    """Which tracker and model made the proposal shown, and how sure it was."""
    if running is not None:
        if proposal is None:
            return f"Proposal: tracker running ({running.describe()}); the earlier proposals are hidden until it ends"
        return (f"Proposal: **provisional**, {running.describe()} still running, confidence {proposal.confidence:.2f}")
    if proposal is None:
        return "Proposal: none"
    flags = f", flagged {', '.join(proposal.flags)}" if proposal.flags else ""
    return f"Proposal: {proposal.model_version}, confidence {proposal.confidence:.2f}{flags}"


def header_markdown(reviewer: str, case: str, frame: int, last: int, state, proposal, running, flagged_left: int) -> str:
    decided = f" by {state.decided_by}" if state.decided_by else ""
    if not state.visible:
        label = "tip not visible"
    else:
        label = "none" if state.box is None else box_text(state.box)
    # A decision settles the frame's flags; they leave the list (they come back if the readings change).
    open_flags = ", ".join(state.flags) if state.severity > 0 and state.flags else "none"
    return (
        f"Reviewer **{reviewer}** | case **{case}** | frame **{frame}** of {last} | **{flagged_left}** flagged left\n\n"
        f"Status: **{state.status}**{decided} | label: {label} | open flags: {open_flags}\n\n"
        f"{proposal_text(proposal, running)}"
    )
