"""``wavecomp bag info BAG``, ``wavecomp bag recover BAG`` and ``wavecomp bag diff A B``
(entry: :func:`bag_main`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .diff import diff_bags, format_diff, identical
from .errors import BagError
from .reader import bag_info, format_info, recover_bag


def bag_main(argv: Sequence[str] | None = None) -> int:
    """``wavecomp bag info BAG`` / ``wavecomp bag recover BAG [-o DIR] [--no-keep] [--force]``.

    ``wavecomp bag diff A B``: 0 when the data topics are byte-identical, 1 when they differ.

    Returns the exit code: 0 ok; 2 refused, with one line on stderr naming the bag: no bag there,
    a damaged storage file (``info`` checks the file, not only metadata.yaml), a bag a recorder
    still writes (``recover``), nothing to recover in it (``recover``: left as it is), or a
    usage error (argparse).
    """
    parser = argparse.ArgumentParser(prog='wavecomp bag', description='Inspect and repair bags.')
    sub = parser.add_subparsers(dest='command', required=True)
    p_info = sub.add_parser(
        'info', help='print files, duration, topics, types, counts (like ros2 bag info)'
    )
    p_info.add_argument('bag', help='bag directory or .mcap file')
    p_info.add_argument(
        '--verify',
        action='store_true',
        help='also read every record and check its CRC (slower; default: the summary and counts)',
    )
    p_rec = sub.add_parser('recover', help='rebuild a bag whose recorder was killed (SIGKILL)')
    p_rec.add_argument('bag', help='bag directory or .mcap file')
    p_rec.add_argument(
        '--output', '-o', help='write the recovered bag to this new directory (default: in place)'
    )
    p_rec.add_argument(
        '--no-keep',
        action='store_true',
        help='delete the damaged file instead of keeping it as <file>.truncated',
    )
    p_rec.add_argument('--force', action='store_true', help='rewrite even a complete bag')
    p_diff = sub.add_parser(
        'diff',
        help='compare two bags\' data topics byte for byte (exit 0 identical, 1 different)',
        description='Compare the data-topic messages (/clock, /wave/*, /deck/*, /stewart/*, '
        '/platform/*) of two bags byte for byte, in log-time order: the determinism check '
        '(same seed, same bag). /diagnostics, /rosout, /parameter_events and the timestamps '
        'are not compared.',
    )
    p_diff.add_argument('a', help='first bag: run directory, bag directory or .mcap file')
    p_diff.add_argument('b', help='second bag')
    args = parser.parse_args(argv)
    try:
        if args.command == 'diff':
            rows = diff_bags(args.a, args.b)
            print(format_diff(rows, args.a, args.b))
            return 0 if identical(rows) else 1
        if args.command == 'info':
            print(format_info(bag_info(args.bag, full_check=args.verify)))
            return 0
        result = recover_bag(
            args.bag, args.output, keep_original=not args.no_keep, force=args.force
        )
        if (
            not result.truncated
            and result.original is None
            and args.output is None
            and not args.force
        ):
            print(f'{result.path}: bag is complete; nothing to recover')
            return 0
        state = f'truncated ({result.error})' if result.truncated else 'complete'
        kept = f'; damaged file kept as {result.original}' if result.original else ''
        print(f'recovered {result.messages} messages into {result.path} (input was {state}){kept}')
        print(format_info(bag_info(result.path)))
        return 0
    except BagError as exc:
        print(f'wavecomp bag {args.command}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(bag_main())
