"""Text from people (reviewer and case names, reasons, store messages naming them) as the UI
shows it: always plain text.

viser renders markdown with raw HTML unsanitised and turns anything that looks like an
address into a link (GFM autolinks, even after backslash escapes), so a name such as
``<img src=x onerror=...>``, ``**Dr** _Lee_`` or ``http://elsewhere`` would run, restyle or
link in every browser that shows it. Lines that show names are therefore HTML elements
whose text is escaped (``html_text``), never markdown; ``markdown_text`` escapes text for the
few markdown elements that show a case name. Control and invisible characters are written
as escapes, and names are cut to ``MAX_NAME_LENGTH`` characters.
"""

from __future__ import annotations

import html
import re

from annotations.errors import printable
from annotations.names import MAX_NAME_LENGTH

_MARKUP = re.compile(r"([\\`*_{}\[\]()#+\-.!|<>~&\"'=:$^@/%])")
# The look of viser's markdown paragraphs, for the HTML lines that replace them.
LINE_STYLE = "margin: 0 0 0.4em 0; font-size: 0.875rem; line-height: 1.45;"
BLOCK_STYLE = "padding: 0 0.75rem 0.4rem 0.75rem;"


def _shown(text: object, limit: int | None) -> str:
    shown = printable(" ".join(str(text).split("\n")))
    if limit is not None and len(shown) > limit:
        shown = shown[: limit - 1] + "\u2026"
    return shown


def html_text(text: object, limit: int | None = None) -> str:
    """``text`` escaped for an HTML element: shown exactly as written, never as markup."""
    return html.escape(_shown(text, limit), quote=True)


def name_html(name: object) -> str:
    """A person's name for an HTML element: plain, at most ``MAX_NAME_LENGTH`` characters."""
    return html_text(name, limit=MAX_NAME_LENGTH)


def html_lines(*lines: str) -> str:
    """Lines of already escaped HTML as one block, looking like viser's markdown paragraphs."""
    body = "".join(f'<p style="{LINE_STYLE}">{line}</p>' for line in lines)
    return f'<div style="{BLOCK_STYLE}">{body}</div>'


def markdown_text(text: object, limit: int | None = None) -> str:
    """``text`` escaped for a viser markdown element (every markdown and HTML character)."""
    return _MARKUP.sub(r"\\\1", _shown(text, limit))
