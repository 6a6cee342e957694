"""Compare the data-topic messages of two runs' bags, byte for byte: ``python tools/bag_diff.py A B``.

A and B are run directories (``runs/<id>``), bag directories or ``.mcap`` files. Per topic it
prints the message counts and how many serialized messages (CDR bytes, in recording order) are
identical, and the first index that differs. The data topics are the contract's physical ones
(/clock, /wave/elevation, /deck/*, /stewart/*, /platform/pose); /diagnostics, /rosout and
/parameter_events carry names, timings and wall-clock values, so they are left out. Exit 0 when
every data topic is identical, 1 otherwise, 2 on a missing or unreadable bag.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

DATA_PREFIXES = ('/clock', '/wave/', '/deck/', '/stewart/', '/platform/')


def mcap_file(path: Path) -> Path:
    """The .mcap of a run directory, a bag directory or the file itself."""
    if path.is_file():
        return path
    found = sorted(path.rglob('*.mcap'))
    if len(found) != 1:
        raise FileNotFoundError(f'{path}: expected one .mcap below it, found {len(found)}')
    return found[0]


def data_messages(path: Path) -> dict[str, list[bytes]]:
    """Topic -> serialized messages in log order, for the data topics only."""
    out: dict[str, list[bytes]] = {}
    with mcap_file(path).open('rb') as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if channel.topic.startswith(DATA_PREFIXES):
                out.setdefault(channel.topic, []).append(bytes(message.data))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('a', type=Path, help='first run directory, bag directory or .mcap')
    ap.add_argument('b', type=Path, help='second one')
    args = ap.parse_args(argv)
    try:
        a, b = data_messages(args.a), data_messages(args.b)
    except (OSError, ValueError, McapError) as exc:  # missing, or unreadable (still being written?)
        print(f'error: {type(exc).__name__}: {exc}', file=sys.stderr)
        return 2
    same = True
    print(f'{"topic":<28}{"n A":>8}{"n B":>8}{"identical":>11}  first difference')
    for topic in sorted(set(a) | set(b)):
        ma, mb = a.get(topic, []), b.get(topic, [])
        n_same = sum(x == y for x, y in zip(ma, mb))
        first = next((i for i, (x, y) in enumerate(zip(ma, mb)) if x != y), None)
        if first is None and len(ma) != len(mb):
            first = min(len(ma), len(mb))
        same &= first is None
        print(f'{topic:<28}{len(ma):>8}{len(mb):>8}{n_same:>11}  {"-" if first is None else first}')
    print('IDENTICAL data topics' if same else 'DIFFERENT data topics')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
