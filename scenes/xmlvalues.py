"""Readers for SimTwo attribute kinds: reals (expressions), integers, booleans, colours.

SimTwo reads a property by walking the element's children in order; each child with the
property's tag updates the attributes it carries, keeping the current value for the others
(so two ``<beam>`` children combine). Every reader here follows that rule.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from lxml import etree

from scenes.errors import SceneWarning, WarningKind
from scenes.expressions import Defines, ExpressionError
from scenes.model import RGBA

_INTEGER = re.compile(r"[+-]?[0-9]+")  # OmniXML's StrToInt: ASCII digits only
_TRUE = {"1", "true"}
_FALSE = {"0", "false"}


@dataclass
class Reader:
    """Reads attributes of one XML file with one constant table, recording warnings.

    file: the file's name as shown in warnings; defines: the parser the file uses.
    """

    file: str
    defines: Defines
    warnings: list[SceneWarning]

    def warn(self, el: etree._Element | None, kind: WarningKind, message: str) -> None:
        """Record a warning at `el`'s line."""
        line = None if el is None else el.sourceline
        self.warnings.append(SceneWarning(kind, message, self.file, line))

    def children(self, el: etree._Element, tag: str) -> Iterator[etree._Element]:
        """Child elements of `el` with exactly this tag (SimTwo names are case-sensitive)."""
        for child in el:
            if child.tag == tag:
                yield child

    def elements(self, el: etree._Element, known: set[str]) -> Iterator[etree._Element]:
        """`el`'s child elements with a known tag; the others get SimTwo's warning."""
        for child in el:
            if not isinstance(child.tag, str):
                continue
            if child.tag in known:
                yield child
            else:
                self.warn(child, "unknown-tag", f"Tag <{child.tag}> not recognised")

    def first(self, el: etree._Element, tag: str) -> etree._Element | None:
        """The first child element with this tag, or None."""
        return next(self.children(el, tag), None)

    def has(self, el: etree._Element, tag: str) -> bool:
        """Whether `el` has a child with this tag (flags such as ``<metallic/>``)."""
        return self.first(el, tag) is not None

    def real(self, el: etree._Element, attr: str, default: float) -> float:
        """A real attribute: a SimTwo expression; on failure the default, with a warning."""
        text = el.get(attr)
        if text is None:
            return default
        try:
            value = self.defines.evaluate(text)
        except ExpressionError as e:
            self.warn(el, "expression", f"[Expression error] <{el.tag} {attr}={text!r}>: {e}")
            return default
        return value

    def reals(self, el: etree._Element, tag: str, attrs: dict[str, float]) -> dict[str, float]:
        """Values of `attrs` read from every `tag` child of `el` in order (see module doc)."""
        values = dict(attrs)
        for child in self.children(el, tag):
            for name in values:
                values[name] = self.real(child, name, values[name])
        return values

    def vec(self, el: etree._Element, tag: str, default: float = 0.0) -> tuple[float, float, float]:
        """An ``x y z`` property such as ``<pos>`` (m) or ``<rot_deg>`` (deg, not converted)."""
        v = self.reals(el, tag, {"x": default, "y": default, "z": default})
        return (v["x"], v["y"], v["z"])

    def rot(self, el: etree._Element, tag: str = "rot_deg") -> tuple[float, float, float]:
        """A ``rot_deg`` property in radians."""
        x, y, z = self.vec(el, tag)
        return (math.radians(x), math.radians(y), math.radians(z))

    def text(self, el: etree._Element, tag: str, attrs: tuple[str, ...], default: str) -> str:
        """A string property: the first of `attrs` present on the last `tag` child, trimmed."""
        value = default
        for child in self.children(el, tag):
            for name in attrs:
                got = child.get(name)
                if got is not None:
                    value = got.strip()
                    break
        return value

    def integer(self, el: etree._Element, tag: str, attr: str, default: int) -> int:
        """An integer attribute (OmniXML GetNodeAttrInt: not an expression; bad → default)."""
        value = default
        for child in self.children(el, tag):
            got = child.get(attr)
            if got is None:
                continue
            if _INTEGER.fullmatch(got.strip()):
                value = int(got.strip())
            else:
                self.warn(child, "expression", f"<{tag} {attr}={got!r}>: not an integer")
        return value

    def boolean(self, el: etree._Element, attr: str, default: bool) -> bool:
        """A boolean attribute: only 1, 0, true and false are understood."""
        got = el.get(attr)
        if got is None:
            return default
        low = got.strip().lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
        self.warn(el, "expression", f"<{el.tag} {attr}={got!r}>: expected 1, 0, true or false")
        return default

    def color(self, el: etree._Element, default: RGBA) -> RGBA:
        """``<color_rgb r g b>`` (0–255 integers) and ``<transparency alpha>`` as RGBA 0–1."""
        rgb = [round(c * 255) for c in default[:3]]
        a = default[3]
        for child in self.children(el, "color_rgb"):
            for i, name in enumerate("rgb"):
                got = child.get(name)
                if got is None:
                    continue
                if _INTEGER.fullmatch(got.strip()):
                    rgb[i] = int(got.strip())
                else:
                    self.warn(child, "expression", f"<color_rgb {name}={got!r}>: not an integer")
        a = self.reals(el, "transparency", {"alpha": a})["alpha"]
        return (rgb[0] / 255, rgb[1] / 255, rgb[2] / 255, a)

    def rgb24(self, el: etree._Element, attr: str, default: RGBA) -> RGBA:
        """A Windows TColor hex string ``BBGGRR`` (the last two digits are red) as RGBA."""
        got = el.get(attr)
        if got is None:
            return default
        try:
            value = int(got.strip().lstrip("$"), 16)
        except ValueError:
            self.warn(el, "expression", f"<{el.tag} {attr}={got!r}>: expected a hex colour BBGGRR")
            return default
        return rgb24_rgba(value, default[3])


def rgb24_rgba(value: int, alpha: float = 1.0) -> RGBA:
    """A Windows TColor $BBGGRR (red in the low byte) as RGBA in [0, 1], with `alpha`."""
    v = int(value)
    return ((v & 0xFF) / 255, ((v >> 8) & 0xFF) / 255, ((v >> 16) & 0xFF) / 255, alpha)


def run_defines(reader: Reader, el: etree._Element) -> None:
    """Apply a ``<defines>`` block to the reader's constant table (spec §1.4).

    ``<const>`` defines or overwrites; ``<arg>`` defines only names not yet defined. As in
    SimTwo, a ``<const>`` without a name re-uses the previous name, and one whose value is
    missing or fails takes the previous constant's value (0 for the first).
    """
    name: str | None = None
    value = 0.0
    for child in el:
        if child.tag not in ("const", "arg"):
            continue
        got_name = child.get("name")
        if got_name is not None:
            name = got_name.strip()
        text = child.get("value")
        if text is not None:
            value = reader.real(child, "value", value)
        if not name:
            reader.warn(child, "expression", f"<{child.tag}> without a name is ignored")
            continue
        define: Callable[[str, float], object] = (
            reader.defines.const if child.tag == "const" else reader.defines.arg
        )
        define(name, value)
        if len(reader.defines) == 257:
            reader.warn(
                child,
                "limit",
                "more than 256 constants: SimTwo's parser reads stale values beyond this",
            )
