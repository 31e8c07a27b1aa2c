"""Reading a BT.CPP v4 file safely into a tree of `XmlElement`s: the size, element-count and
nesting limits, and the DTD/entity refusal (defusedxml). Nothing here knows node types."""

from __future__ import annotations

import os

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import ParseError

from defusedxml import DefusedXmlException
from defusedxml.ElementTree import DefusedXMLParser

from robots.schema import file_kind
from robots.errors import CosearchError

MAX_BYTES = 1_000_000      # a mission tree is a few kB; this is generous
MAX_ELEMENTS = 20_000      # elements in the file
MAX_DEPTH = 64             # element nesting in the file
_POSITION = re.compile(r":\s*line \d+, column \d+\s*$")


class TreeError(CosearchError):
    """A behaviour-tree file is wrong; the message is one sentence with file and line."""



@dataclass
class XmlElement:
    """One element with the line it starts on."""

    tag: str
    attrs: dict[str, str]
    line: int
    children: list["XmlElement"] = field(default_factory=list)
    text: str = ""


class _Target:
    """A parser target that keeps line numbers and enforces the size limits."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.stack: list[XmlElement] = []
        self.root: XmlElement | None = None
        self.count = 0
        self.expat: Any = None

    def start(self, tag: str, attrs: dict[str, str]) -> None:
        line = self.expat.CurrentLineNumber
        self.count += 1
        if self.count > MAX_ELEMENTS:
            raise TreeError(f"{self.source}: line {line}: the file has more than {MAX_ELEMENTS} elements")
        if len(self.stack) >= MAX_DEPTH:
            raise TreeError(f"{self.source}: line {line}: elements are nested more than {MAX_DEPTH} deep")
        element = XmlElement(tag, dict(attrs), line)
        if self.stack:
            self.stack[-1].children.append(element)
        else:
            self.root = element
        self.stack.append(element)

    def end(self, tag: str) -> None:
        self.stack.pop()

    def data(self, text: str) -> None:
        if self.stack:
            self.stack[-1].text += text

    def close(self) -> XmlElement | None:
        return self.root


def read_source(path_or_text: str | Path, source: str | None = None) -> tuple[str, str | bytes]:
    """(source name, content) for a path or XML text; with `source`, always text (bytes or
    str) named so, never a path (XML from a log must not name a file to read)."""
    if source is not None or isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<"):
        name = source or "<string>"
        if not isinstance(path_or_text, (str, bytes)):
            raise TypeError(f"expected XML text for {name}, got {type(path_or_text).__name__}")
        size = len(path_or_text) if isinstance(path_or_text, bytes) else len(path_or_text.encode("utf-8", "replace"))
        if size > MAX_BYTES:
            raise TreeError(f"{name}: line 1: the XML is larger than the {MAX_BYTES} byte limit")
        return name, path_or_text
    path = Path(path_or_text)
    source = str(path)
    try:
        # A FIFO blocks the open and a device may act on it: refuse them before opening, and
        # open without blocking should the path change between the two.
        if path.is_dir():
            raise IsADirectoryError(21, "Is a directory")
        kind = file_kind(os.stat(path).st_mode)
        if kind is not None:
            raise TreeError(f"{source}: is {kind}, not a regular file; expected a tree XML file")
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise TreeError(f"{source}: line 1: the file is {size} bytes, larger than the {MAX_BYTES} byte limit")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
        with os.fdopen(fd, "rb") as handle:
            kind = file_kind(os.fstat(handle.fileno()).st_mode)
            if kind is not None:
                raise TreeError(f"{source}: is {kind}, not a regular file; expected a tree XML file")
            data = handle.read(MAX_BYTES + 1)
    except OSError as exc:
        raise TreeError(f"{source}: cannot read the file ({exc.strerror or exc})") from None
    if len(data) > MAX_BYTES:
        raise TreeError(f"{source}: line 1: the file is larger than the {MAX_BYTES} byte limit")
    return source, data


def _dash_pair_in_comment(content: str | bytes, line: int, column: int) -> bool:
    """Whether expat's error at (line, 0-based column) is a '--' inside a comment, which it
    reports only as "invalid token": the two characters before the column are '--' and a
    '<!--' before them is still open. Expat counts the column in characters (a BOM is one);
    bytes are read as UTF-8 with one replacement character a bad byte, which counts a
    single-byte encoding's characters right too. A file in a wider encoding (UTF-16) fails
    the check and keeps expat's own words."""
    text = content.decode("utf-8", "replace") if isinstance(content, bytes) else content
    lines = text.split("\n")
    if not 1 <= line <= len(lines) or column < 2 or lines[line - 1][column - 2:column] != "--":
        return False
    before = "\n".join(lines[:line - 1] + [lines[line - 1][:column - 2]])
    opened = before.rfind("<!--")
    return opened >= 0 and before.find("-->", opened + 4) < 0


def parse_xml(source: str, content: str | bytes) -> XmlElement:
    target = _Target(source)
    parser = DefusedXMLParser(target=target, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    target.expat = parser.parser
    try:
        parser.feed(content)
        root = parser.close()
    except DefusedXmlException:
        line = parser.parser.CurrentLineNumber
        raise TreeError(f"{source}: line {line}: DTDs and entity declarations are not allowed in a behaviour-tree "
                        f"file") from None
    except ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else parser.parser.CurrentLineNumber
        if getattr(exc, "position", None) and _dash_pair_in_comment(content, *exc.position):
            raise TreeError(f"{source}: line {line}: '--' is not allowed inside an XML comment "
                            f"(end it with '-->' or write '- -')") from None
        reason = _POSITION.sub("", str(exc))
        raise TreeError(f"{source}: line {line}: malformed XML ({reason})") from None
    except LookupError as exc:     # expat asks Python for the declared encoding (found by make fuzz)
        raise TreeError(f"{source}: line 1: the XML declaration names an encoding Python does not know "
                        f"({' '.join(str(exc).split())[:80]}); use UTF-8") from None
    if root is None:
        raise TreeError(f"{source}: line 1: the file has no XML element")
    return root

