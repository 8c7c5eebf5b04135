"""Text from outside the console, made inert before it reaches viser's markdown or HTML.

viser renders ``add_markdown`` content with raw HTML passed through unsanitised (its own
docs: "markdown must come from a trusted server"), and ``add_html`` as ``innerHTML``. Every
string the console did not write itself (client labels, prompt reasons, scene and session
names, event details, errors) goes through ``markdown_text`` first: an
``<iframe srcdoc=…>`` in a client's name must show as those characters, not run.
"""

from __future__ import annotations

import re

__all__ = ["markdown_text"]

# Every character that CommonMark/GFM gives a meaning: a backslash before any ASCII
# punctuation is a literal (CommonMark §2.4), so escaping all of it is always safe.
_MARKDOWN_PUNCTUATION = re.compile(r"([\\`*_{}\[\]()#+\-.!|~:>=/\"'$%;,?@^])")
_BREAKS = re.compile(r"[\r\n\t\v\f\u2028\u2029]+")


def markdown_text(value: object, *, max_length: int = 500) -> str:
    """``value`` as one inline run of literal text in markdown, at most ``max_length``
    characters of it (an ellipsis marks a cut).

    HTML is turned into entities, so no tag or comment can open; every ASCII punctuation
    character is backslash-escaped, so no link, image, emphasis, code span, heading, table,
    autolink or GFM extension can start; line breaks become spaces, so no block (a list, a
    quote, a fenced block) can either. What the reader sees is the original text.
    """
    text = _BREAKS.sub(" ", str(value))
    if len(text) > max_length:
        text = text[: max_length - 1] + "…"
    escaped = _MARKDOWN_PUNCTUATION.sub(r"\\\1", text)
    # '<' and '&' as entities (after the backslashes: an entity's own '&' and ';' stay
    # as they are, and '\&lt;' would show the backslash).
    return escaped.replace("&", "&amp;").replace("<", "&lt;")
