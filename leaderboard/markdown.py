"""Markdown in the site's texts (challenge and phase descriptions, the metrics' meanings).

Rendered with markdown-it-py's CommonMark parser with raw HTML turned off: every ``<`` of the text
is escaped, and links keep only safe schemes (markdown-it's ``validateLink`` drops ``javascript:``,
``vbscript:``, ``file:`` and ``data:`` other than images). Links get ``rel="nofollow noopener"``.
The pages' Content-Security-Policy forbids scripts besides.
"""

from __future__ import annotations

from functools import lru_cache

from markupsafe import Markup


@lru_cache(maxsize=1)
def _parser():
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False, "linkify": False, "typographer": False})
    md.disable("image")                 # no images from the outside on the site's pages

    def link_open(renderer, tokens, idx, options, env):
        tokens[idx].attrSet("rel", "nofollow noopener")
        return renderer.renderToken(tokens, idx, options, env)

    md.add_render_rule("link_open", link_open)
    return md


def render(text: str | None) -> Markup:
    """Block Markdown (paragraphs, lists, code) as safe HTML."""
    return Markup(_parser().render(text or ""))


def render_inline(text: str | None) -> Markup:
    """One line of Markdown (code spans, emphasis, links) as safe HTML, without a paragraph."""
    return Markup(_parser().renderInline(text or ""))
