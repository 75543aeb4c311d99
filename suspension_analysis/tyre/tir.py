"""Reader and writer of TYDEX / MF-Tyre ``.tir`` property files.

A ``.tir`` file is a list of ``[SECTION]`` blocks holding ``KEY = VALUE  $comment`` lines. Values are
numbers (``1.5``, ``-3e-4``, Fortran ``1.0D+03``) or quoted strings (``'meter'``); a value may be blank.
Lines starting with ``$`` or ``!`` are comments. Some sections (e.g. ``[SHAPE]``) hold tables
(``{radial width}`` followed by rows of numbers); those lines are kept verbatim and written back.

The parser is generic (no MF version logic); :mod:`suspension_analysis.tyre.params` turns a parsed file
into a complete, validated coefficient set. ``format_tir(parse_tir(text))`` keeps every section, key,
value and comment, so ``parse_tir(format_tir(t)) == t`` (round trip) for any parsed ``t``.

Hand-written rather than a library: no maintained PyPI package reads ``.tir`` files without pulling
in a full tyre toolbox, and the format is a handful of rules.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from suspension_analysis.tyre.errors import TirError

TirValue = float | str | None
"""A value of a ``.tir`` entry: a number, a string (quotes removed) or ``None`` (blank)."""

_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_SECTION_RE = re.compile(r"^\[\s*([A-Za-z0-9_ ]+?)\s*\]")


@dataclass
class TirEntry:
    """One ``KEY = VALUE $comment`` line. ``line`` is its 1-based line number in the source (0 if made)."""

    key: str
    value: TirValue
    comment: str = ""
    line: int = 0

    def __eq__(self, other: object) -> bool:  # line numbers do not take part in equality
        if not isinstance(other, TirEntry):
            return NotImplemented
        return (self.key, self.comment) == (other.key, other.comment) and _same_value(self.value, other.value)


def _same_value(a: TirValue, b: TirValue) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


@dataclass
class TirSection:
    """A ``[NAME]`` block: its entries in file order, and verbatim non-entry lines (tables, comments)."""

    name: str
    entries: list[TirEntry] = field(default_factory=list)
    raw_lines: list[str] = field(default_factory=list)
    header_comment: str = ""


@dataclass
class TirFile:
    """A parsed ``.tir`` file: sections in file order. Keys are stored upper case."""

    sections: list[TirSection] = field(default_factory=list)
    path: str | None = None
    preamble: list[str] = field(default_factory=list)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TirFile):
            return NotImplemented
        return self.sections == other.sections and self.preamble == other.preamble

    def section(self, name: str) -> TirSection | None:
        """The section called ``name`` (case-insensitive), or ``None``."""
        for s in self.sections:
            if s.name.upper() == name.upper():
                return s
        return None

    def find(self, key: str) -> TirEntry | None:
        """The last entry called ``key`` in any section (later entries win, as in MF-Tyre readers)."""
        found = None
        for s in self.sections:
            for e in s.entries:
                if e.key == key.upper():
                    found = e
        return found

    def get(self, key: str, default: TirValue = None) -> TirValue:
        """Value of ``key`` (``default`` if absent or blank)."""
        e = self.find(key)
        return default if e is None or e.value is None else e.value

    def set(self, key: str, value: TirValue, section: str | None = None, comment: str = "") -> None:
        """Set ``key`` to ``value``; appends it to ``section`` (created if needed) when absent."""
        e = self.find(key)
        if e is not None:
            e.value = value
            if comment:
                e.comment = comment
            return
        if section is None:
            raise TirError("new key needs a section", key=key.upper())
        s = self.section(section)
        if s is None:
            s = TirSection(section.upper())
            self.sections.append(s)
        s.entries.append(TirEntry(key.upper(), value, comment))

    def entries(self) -> dict[str, TirEntry]:
        """All entries by key (later duplicates win)."""
        out: dict[str, TirEntry] = {}
        for s in self.sections:
            for e in s.entries:
                out[e.key] = e
        return out


def _parse_value(text: str, key: str, line: int, path: str | None) -> tuple[TirValue, str]:
    """Split ``VALUE $comment`` into a value and a comment."""
    text = text.strip()
    if text[:1] in ("'", '"'):
        q = text[0]
        end = text.find(q, 1)
        if end < 0:
            raise TirError(f"unterminated string {text!r}", key=key, line=line, path=path)
        value: TirValue = text[1:end]
        rest = text[end + 1 :].strip()
        comment = rest[1:].strip() if rest[:1] in ("$", "!") else rest
        return value, comment
    cut = len(text)
    for mark in ("$", "!"):
        i = text.find(mark)
        if 0 <= i < cut:
            cut = i
    token = text[:cut].strip()
    comment = text[cut + 1 :].strip() if cut < len(text) else ""
    if token == "":
        return None, comment
    try:
        number = float(token.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise TirError(
            f"value {token!r} is not a number (strings must be quoted)", key=key, line=line, path=path
        ) from None
    return number, comment


def parse_tir(text: str, path: str | None = None) -> TirFile:
    """Parse the text of a ``.tir`` file. Raises :class:`TirError` (with key and line) on a bad line."""
    tir = TirFile(path=path)
    current: TirSection | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line == "":
            continue
        m = _SECTION_RE.match(line)
        if m:
            rest = line[m.end() :].strip()
            current = TirSection(m.group(1).strip().upper(), header_comment=rest)
            tir.sections.append(current)
            continue
        if line[0] in "$!":
            # Comment lines (the dashed banners) carry no data; they are regenerated by the writer.
            continue
        if "=" in line and _KEY_RE.match(line.split("=", 1)[0].strip()):
            key_text, value_text = line.split("=", 1)
            key = key_text.strip().upper()
            if current is None:
                raise TirError("entry before the first [SECTION] header", key=key, line=lineno, path=path)
            value, comment = _parse_value(value_text, key, lineno, path)
            current.entries.append(TirEntry(key, value, comment, lineno))
            continue
        if current is not None and (line[0] == "{" or _is_number_row(line)):
            current.raw_lines.append(line)
            continue
        raise TirError(f"cannot read line {raw!r}", line=lineno, path=path)
    if not tir.sections:
        raise TirError("no [SECTION] found; not a .tir file", path=path)
    return tir


def _is_number_row(line: str) -> bool:
    try:
        [float(x.replace("D", "E")) for x in line.split()]
    except ValueError:
        return False
    return True


def read_tir(path: str | Path) -> TirFile:
    """Read and parse a ``.tir`` file (latin-1 tolerant). Raises :class:`TirError` on a bad file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        text = p.read_text(encoding="latin-1")
    except OSError as exc:
        raise TirError(f"cannot read file: {exc.strerror}", path=str(p)) from exc
    return parse_tir(text, path=str(p))


def _format_value(value: TirValue) -> str:
    if value is None:
        return ""
    if isinstance(value, str):
        return f"'{value}'"
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(float(value))  # shortest round-trip form


def format_tir(tir: TirFile) -> str:
    """Text of ``tir`` in the usual layout (banner, ``[SECTION]``, aligned ``KEY = VALUE $comment``)."""
    out: list[str] = list(tir.preamble)
    for s in tir.sections:
        if s.name != "MDI_HEADER":
            out.append("$" + "-" * max(1, 70 - len(s.name)) + s.name.lower())
        out.append(f"[{s.name}]" + (f" {s.header_comment}" if s.header_comment else ""))
        for e in s.entries:
            text = f"{e.key:<25}= {_format_value(e.value):<22}"
            if e.comment:
                text += f" ${e.comment}"
            out.append(text.rstrip())
        out.extend(s.raw_lines)
    return "\n".join(out) + "\n"


def write_tir(tir: TirFile, path: str | Path) -> None:
    """Write ``tir`` to ``path`` (see :func:`format_tir`)."""
    Path(path).write_text(format_tir(tir), encoding="utf-8")
