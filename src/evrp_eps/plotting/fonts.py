"""Station and EV names on figures, in a font that has their characters.

Matplotlib draws a character its font lacks as an empty box, with one warning
per character and figure. Names from a real network are often in another script
(Japanese, Chinese, Cyrillic...), so a label is drawn in the default font where
that has every character, else with an installed font that has the rest as a
fallback, and else by the node's id (or its index) instead of its name; the
figure then warns once, naming a character no installed font has.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass


class MissingGlyphWarning(UserWarning):
    """Names on a figure use characters that no installed font has."""


@functools.cache
def _default_font() -> tuple[str, frozenset[int]]:
    from matplotlib import font_manager, ft2font

    path = font_manager.findfont(font_manager.FontProperties())
    return font_manager.FontProperties(fname=path).get_name(), frozenset(
        ft2font.FT2Font(path).get_charmap())


@functools.cache
def _installed_fonts() -> tuple[tuple[str, str], ...]:
    """(family, file) of every installed font, each family once."""
    from matplotlib import font_manager

    seen: dict[str, str] = {}
    for entry in font_manager.fontManager.ttflist:
        if not entry.name.startswith("Last Resort"):  # (a box for every character)
            seen.setdefault(entry.name, entry.fname)
    return tuple(seen.items())


@functools.cache
def _charmap(path: str) -> frozenset[int]:
    from matplotlib import ft2font

    try:
        return frozenset(ft2font.FT2Font(path).get_charmap())
    except (OSError, RuntimeError, ValueError):  # a font file matplotlib cannot open
        return frozenset()


def _missing(text: str, charmap: frozenset[int]) -> set[str]:
    return {c for c in text if not c.isspace() and ord(c) not in charmap}


@functools.cache
def font_for(text: str) -> tuple[list[str] | None, str]:
    """(font families to draw ``text`` in, None for the default; the characters
    that no installed font has, '' if none)."""
    family, charmap = _default_font()
    missing = _missing(text, charmap)
    if not missing:
        return None, ""
    for other, path in _installed_fonts():  # (scanned only for names the default lacks)
        if other != family and not _missing("".join(missing), _charmap(path)):
            return [family, other], ""
    return None, "".join(sorted(missing))


def literal(text: str) -> str:
    """``text`` as matplotlib should draw it: as written. (Between two ``$``
    matplotlib reads a formula, and a name such as ``Lot $5_$10`` would fail to
    draw.)"""
    return text.replace("$", r"\$")


LABEL_CHARS = 24
"""Most characters of a name on a figure."""


def shorten(text: str) -> str:
    """``text`` cut to :data:`LABEL_CHARS` characters, the last an ellipsis."""
    return text if len(text) <= LABEL_CHARS else text[: LABEL_CHARS - 1].rstrip() + "\u2026"


@dataclass
class Labeller:
    """Chooses each label of one figure, and warns once for the names it could not
    draw."""

    lacking: str = ""
    """Characters of names that no installed font has, met so far."""
    example: str = ""

    def label(self, name: str, *fallbacks: str) -> tuple[str, dict]:
        """(text, text keyword arguments) for ``name``, else the first of
        ``fallbacks`` whose characters can be drawn; a text longer than
        :data:`LABEL_CHARS` is cut there, with an ellipsis (a long site name ran
        over its neighbours and, on the battery figure, squeezed the plot)."""
        first = shorten(name)
        for text in (first, *map(shorten, fallbacks)):
            families, missing = font_for(text)
            if not missing:
                if text != first and not self.example:
                    self.example = name
                return literal(text), ({"fontfamily": families} if families else {})
            self.lacking += missing
        return literal(shorten(fallbacks[-1] if fallbacks else name)), {}

    def warn(self) -> None:
        if self.example:
            chars = "".join(sorted(set(self.lacking)))[:10]
            warnings.warn(f"names such as {self.example!r} use characters that no installed "
                          f"font has ({chars}): the figure labels them by id or number; install a font "
                          "that has them (for Japanese or Chinese names, e.g. Noto Sans CJK) "
                          "to see the names", MissingGlyphWarning, stacklevel=3)
