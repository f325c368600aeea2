"""Read and replace entries of a ROSCO input file (DISCON.IN).

Each entry is one line ``<value(s)>   ! <Name>   - <description>`` (ROSCO's
``ReadControlParameterFileSub`` finds an entry by the name after the ``!``). Replacing an
entry keeps the comment and writes the values with 12 significant digits: the toolbox
writes e.g. ``AWC_freq`` with 4 decimals, which for f_e = 0.0126 Hz is a 0.15 % frequency
error (2.7 deg of helix phase after 400 s).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

_ENTRY = re.compile(r"^(?P<value>[^!]*?)\s*!\s*(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?P<rest>.*)$")


class DisconEntryError(ValueError):
    """An entry asked for is not in the input file."""


def _format(value: float | int | str | Sequence[float]) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "  ".join(_format(v) for v in value)
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return f"{float(value):.12g}"


def read_entries(text: str) -> dict[str, str]:
    """Entry name -> value text (as written) of every ``value ! Name`` line."""
    entries = {}
    for line in text.splitlines():
        m = _ENTRY.match(line)
        if m and m.group("value").strip():
            entries.setdefault(m.group("name"), m.group("value").strip())
    return entries


def replace_entries(text: str, values: Mapping[str, float | int | str | Sequence[float]],
                    source: str = "DISCON.IN") -> str:
    """``text`` with the values of the entries named in ``values`` replaced (first
    occurrence of each name). Raises :class:`DisconEntryError` naming ``source`` and the
    entries it lacks."""
    done: set[str] = set()
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        m = _ENTRY.match(line.rstrip("\n"))
        if not m or m.group("name") not in values or m.group("name") in done:
            continue
        name = m.group("name")
        ending = "\n" if line.endswith("\n") else ""
        lines[i] = f"{_format(values[name]):<19} ! {name}{m.group('rest')}{ending}"
        done.add(name)
    missing = sorted(set(values) - done)
    if missing:
        raise DisconEntryError(f"{source}: no entry {missing} (lines 'value ! Name ...')")
    return "".join(lines)
