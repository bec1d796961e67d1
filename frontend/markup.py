"""Text from users and hardware made inert before it reaches viser markdown or HTML.

viser renders markdown with raw HTML enabled (``rehypeRawDom``: "renders raw HTML without
sanitization"), and ``add_html`` sets ``innerHTML``; a run name such as
``<iframe srcdoc="<script>…</script>">`` would run script in every operator's dashboard.
Everything not written by this program — run names, event texts, camera ids, calibration notes,
fault texts, mode names — goes through :func:`md_text` (markdown) or :func:`html_text` (HTML).

:func:`md_text` backslash-escapes every ASCII punctuation character: CommonMark (and GFM, which
viser uses) renders an escaped character as itself, literally, so the operator reads exactly
what was typed while no HTML tag, entity, link, emphasis or table cell boundary can form.
Notifications and GUI labels are React text (escaped by React) and need neither.
"""

from __future__ import annotations

import html
import re
import string

MAX_CHARS = 300
_PUNCTUATION = frozenset(string.punctuation)
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]+")


def _one_line(text: object, max_chars: int) -> str:
    s = _CONTROL.sub(" ", str(text))  # a newline would end a table row or open a block
    return s if len(s) <= max_chars else s[: max_chars - 1] + "…"


def md_text(text: object, max_chars: int = MAX_CHARS) -> str:
    """``text`` as literal markdown text on one line (at most ``max_chars`` characters)."""
    return "".join("\\" + c if c in _PUNCTUATION else c for c in _one_line(text, max_chars))


def html_text(text: object, max_chars: int = MAX_CHARS) -> str:
    """``text`` as literal HTML text (quotes escaped too: safe inside an attribute)."""
    return html.escape(_one_line(text, max_chars), quote=True)
