"""Names people can trust: team, member and method names as pages, exports and ``/admin`` show them.

A displayed name may hold no invisible or reordering character: Unicode general categories Cc
(controls, NUL included), Cf (format: zero-width characters, the bidirectional embeddings,
overrides and isolates such as U+202E), Zl and Zp (line and paragraph separators), Co (private
use), Cs (surrogates) and Cn (unassigned). Two team names name the same team when their keys
agree: NFKC, case folding, then the confusable skeleton of Unicode TR39 (from the confusables data
of the confusable-homoglyphs package), so ``Team A`` written with a Cyrillic ``Т`` or a Greek
``Α`` is the existing ``Team A``.
"""

from __future__ import annotations

import unicodedata

#: General categories a displayed name may not contain (see the module's docstring).
REFUSED_CATEGORIES = frozenset({"Cc", "Cf", "Zl", "Zp", "Co", "Cs", "Cn"})


class NameRefused(ValueError):
    """A name that cannot be shown as it is; the message is the line for the user."""


def check_display_name(text: str, what: str) -> str:
    """``text`` unchanged when every character is visible and keeps its place, else
    :class:`NameRefused` naming the first offending character."""
    for ch in text:
        cat = unicodedata.category(ch)
        if cat in REFUSED_CATEGORIES:
            label = unicodedata.name(ch, "unnamed")
            raise NameRefused(f"{what}: character U+{ord(ch):04X} ({label}) is invisible or reorders the text "
                              "around it; expected visible characters only")
    return text


_classes: dict[str, str] | None = None
_MARKS = "\u200e\u200f"          # the data wraps right-to-left sequences in direction marks


def _confusable_classes() -> dict[str, str]:
    """Each character of Unicode's confusables data -> the representative of its confusable class.

    The data (``confusables.txt`` of TR39, as the confusable-homoglyphs package ships it) links
    each character to the prototype it is confused with and back; a class is a connected set of
    such links, and its representative is the all-ASCII sequence in it where there is one (so
    ``m`` becomes ``rn``), else its smallest member: two strings with the same characters' classes
    look alike, as two strings with the same TR39 skeleton do."""
    global _classes
    if _classes is None:
        from confusable_homoglyphs.confusables import confusables_data

        parent: dict[str, str] = {}

        def find(x: str) -> str:
            while parent.setdefault(x, x) != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for key, glyphs in confusables_data.items():
            for glyph in glyphs:
                a, b = find(key.strip(_MARKS)), find(glyph["c"].strip(_MARKS))
                if a != b:
                    parent[max(a, b)] = min(a, b)
        members: dict[str, list[str]] = {}
        for x in list(parent):
            members.setdefault(find(x), []).append(x)
        _classes = {}
        for group in members.values():
            ascii_multi = sorted(m for m in group if len(m) > 1 and m.isascii())
            rep = ascii_multi[0] if ascii_multi else min((m for m in group if len(m) == 1), default=min(group))
            _classes.update({m: rep for m in group if len(m) == 1})
    return _classes


def skeleton(text: str) -> str:
    """Unicode TR39's skeleton: NFD, each character replaced by its confusable class's
    representative, NFD again."""
    classes = _confusable_classes()
    return unicodedata.normalize("NFD", "".join(classes.get(ch, ch) for ch in unicodedata.normalize("NFD", text)))


def name_key(text: str) -> str:
    """What two names must differ in to be two teams: the skeleton of the NFKC name, case-folded,
    and the skeleton of that (spaces at the ends dropped). The first skeleton sees the letters as
    written (a Cyrillic capital TE is a Latin T), the second makes the comparison ignore case."""
    return skeleton(skeleton(unicodedata.normalize("NFKC", text.strip())).casefold())
