"""``wavecomp bag diff A B``: are two runs' data-topic messages byte-identical?

The determinism check of the project (issue 17's "same seed, same bag", issue 14's "every mode
gives the same bag"): per topic, the serialized messages (CDR bytes) in log-time order are
compared one by one. Only the data topics count (:data:`DATA_PREFIXES`: /clock, /wave/*, /deck/*,
/stewart/*, /platform/*): /diagnostics, /rosout and /parameter_events carry node names, wall-clock
values and timings, and the recorded timestamps (log and publish time) are not compared.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import NamedTuple

from .reader import read_messages

#: topic prefixes of the physical data the graph computes (DESIGN.md §4)
DATA_PREFIXES = ('/clock', '/wave/', '/deck/', '/stewart/', '/platform/')


class TopicDiff(NamedTuple):
    """One topic of two bags: message counts, how many are identical, the first index differing
    (None: none; a length difference counts from the shorter's end)."""

    topic: str
    n_a: int
    n_b: int
    identical: int
    first_difference: int | None


def data_messages(path: str | os.PathLike[str]) -> dict[str, list[bytes]]:
    """Topic -> serialized messages in log-time order, for the data topics of the bag at ``path``.

    Raises:
        BagError: no bag there, or an unclosed / damaged one.
    """
    out: dict[str, list[bytes]] = {}
    for m in read_messages(path):
        if m.topic.startswith(DATA_PREFIXES):
            out.setdefault(m.topic, []).append(bytes(m.data))
    return out


def diff_bags(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> list[TopicDiff]:
    """Per data topic of either bag (sorted), how the two compare."""
    ma, mb = data_messages(a), data_messages(b)
    rows = []
    for topic in sorted(set(ma) | set(mb)):
        xa, xb = ma.get(topic, []), mb.get(topic, [])
        same = [x == y for x, y in zip(xa, xb)]
        first = next((i for i, s in enumerate(same) if not s), None)
        if first is None and len(xa) != len(xb):
            first = min(len(xa), len(xb))
        rows.append(TopicDiff(topic, len(xa), len(xb), sum(same), first))
    return rows


def identical(rows: Sequence[TopicDiff]) -> bool:
    """Every data topic identical (and there was at least one)."""
    return bool(rows) and all(r.first_difference is None for r in rows)


def format_diff(rows: Sequence[TopicDiff], a: str, b: str) -> str:
    lines = [
        f'A: {a}',
        f'B: {b}',
        f'{"topic":<28}{"n A":>8}{"n B":>8}{"identical":>11}  first difference',
    ]
    for r in rows:
        first = '-' if r.first_difference is None else str(r.first_difference)
        lines.append(f'{r.topic:<28}{r.n_a:>8}{r.n_b:>8}{r.identical:>11}  {first}')
    if not rows:
        lines.append('(no data topic in either bag)')
    lines.append(
        'IDENTICAL: every data topic byte for byte' if identical(rows) else 'DIFFERENT data topics'
    )
    return '\n'.join(lines)
