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


def readings_text(state) -> str:
    """Who made each reading of the frame and how (escaped HTML), for the reviewer."""
    parts = []
    for letter, origin in (("A", state.reading_a), ("B", state.reading_b)):
        if origin is None:
            parts.append(f"{letter} none")
        elif origin.origin == "browser":
            parts.append(f"{letter} {name_html(origin.reader)}, in the browser")
        else:
            parts.append(f"{letter} {name_html(origin.reader)}, file {html_text(origin.file)}")
    return "Readings: " + " | ".join(parts)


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
        readings_text(state),
    )


def reading_header_html(reviewer: str, side: str, case: str, frame: int, last: int, mine, unread_left: int) -> str:
    """The header while reading: the mode, and the reader's own reading only (blind double reading)."""
    letter = side[-1].upper()
    return html_lines(
        f"<b>Reading as {letter}</b>: {name_html(reviewer)} | case <b>{html_text(case)}</b> | frame <b>{frame}</b> of "
        f"{last} | <b>{unread_left}</b> not read yet",
        f"Your reading {letter}: {html_text(mine.describe())}",
        "The other reading, the consensus, the label and the proposal are hidden while you read.",
    )
