"""Reading SimTwo XML files safely and finding files the way SimTwo (on Windows) does."""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from scenes.errors import SceneError

# No DTDs, no entity expansion, no network: scene files come from strangers.
_PARSER = etree.XMLParser(
    resolve_entities=False,
    no_network=True,
    load_dtd=False,
    dtd_validation=False,
    huge_tree=False,
    remove_comments=True,
    remove_pis=True,
)
_COMMENT = re.compile(rb"<!--(.*?)-->", re.DOTALL)
_DOCTYPE = re.compile(rb"<!DOCTYPE", re.IGNORECASE)


def _blank(match: re.Match[bytes]) -> bytes:
    # Keep newlines so lxml's line numbers still match the file.
    return b"".join(b"\n" if c == 0x0A else b" " for c in match.group(0))


def parse_xml(path: Path, display: str | None = None) -> etree._Element:
    """Root element of an XML file, parsed as leniently as SimTwo's OmniXML does.

    Comments are blanked before parsing (SimTwo accepts ``--`` inside them) and leading
    whitespace before the XML declaration is dropped. Documents with a DTD are refused.

    Raises:
        SceneError: the file cannot be read or is not well-formed; the message names the
            file and line.
    """
    name = display or str(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise SceneError(f"{name}: cannot read file: {e.strerror or e}") from e
    return parse_xml_bytes(data, name)


def parse_xml_bytes(data: bytes, name: str) -> etree._Element:
    """Root element of XML bytes; see `parse_xml`. `name` is used in error messages."""
    data = data.removeprefix(b"\xef\xbb\xbf")  # a UTF-8 byte-order mark, as Notepad writes
    data = _COMMENT.sub(_blank, data)
    stripped = data.lstrip()
    # Count the lines removed so reported lines stay those of the file.
    removed_lines = data[: len(data) - len(stripped)].count(b"\n")
    doctype = _DOCTYPE.search(stripped)
    if doctype:
        line = stripped[: doctype.start()].count(b"\n") + 1 + removed_lines
        raise SceneError(f"{name}:{line}: DTDs are not allowed in scene files (<!DOCTYPE>)")
    if not stripped:
        raise SceneError(f"{name}:1: empty file, expected an XML document")
    try:
        root = etree.fromstring(stripped, _PARSER)
    except etree.XMLSyntaxError as e:
        line = (e.lineno or 1) + removed_lines
        raise SceneError(f"{name}:{line}: malformed XML: {e.msg}") from e
    if removed_lines:
        for el in root.iter():
            if el.sourceline is not None:
                el.sourceline += removed_lines
    return root


def _listing(folder: Path) -> dict[str, str]:
    try:
        return {p.name.lower(): p.name for p in folder.iterdir()}
    except OSError:
        return {}


def resolve_file(folder: Path, name: str) -> Path | None:
    """Path of the file `name` (relative to `folder`), matched case-insensitively.

    SimTwo runs on Windows, so ``AGV.xml`` finds ``agv.xml`` and backslashes separate
    folders. Returns None when no such file exists.
    """
    parts = [p for p in name.strip().replace("\\", "/").split("/") if p not in ("", ".")]
    if not parts:
        return None
    current = folder
    for part in parts:
        if part == "..":
            current = current.parent
            continue
        exact = current / part
        try:
            if exact.exists():
                current = exact
                continue
        except OSError:  # a name the file system cannot even hold (too long, say)
            return None
        real = _listing(current).get(part.lower())
        if real is None:
            return None
        current = current / real
    return current if current.is_file() else None


@dataclass
class SceneFiles:
    """The files one scene load reads: found in its folder, hashed as they are read.

    folder: the scene folder; digest: SHA-256 over every file read (names and bytes), the
    scene's content hash.
    """

    folder: Path
    digest: hashlib._Hash = field(default_factory=hashlib.sha256)

    def name(self, path: Path) -> str:
        """`path` relative to the scene folder, as warnings and errors show it."""
        try:
            return str(path.relative_to(self.folder))
        except ValueError:
            return str(path)

    def resolve(self, name: str) -> Path | None:
        """The file called `name` in the scene folder (case-insensitive), or None."""
        return resolve_file(self.folder, name) if name.strip() else None

    def add(self, path: Path, data: bytes | None = None) -> None:
        """Add a file's name and bytes to the content hash."""
        content = path.read_bytes() if data is None else data
        self.digest.update(self.name(path).lower().encode() + b"\0" + content + b"\0")

    def read(self, path: Path) -> etree._Element:
        """Parse an included XML file (see `parse_xml`), adding it to the content hash."""
        data = path.read_bytes()
        self.add(path, data)
        return parse_xml_bytes(data, self.name(path))
