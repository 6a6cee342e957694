"""``python -m wave_predictor --predictor NAME [--ros-args ...]``: run one predictor node.

The orchestrator starts every predictor this way (same node name and topics for all of them);
the console scripts fft_kalman_node, ar_node, ar_short_node and persistence_node (and wave_sim's
oracle_node) do the same.
"""

from __future__ import annotations

import sys

from wave_predictor.nodes import run_predictor_node


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    name = 'fft_kalman'
    if '--predictor' in argv:
        i = argv.index('--predictor')
        if i + 1 >= len(argv):
            print(
                'usage: python -m wave_predictor --predictor NAME [--ros-args ...]', file=sys.stderr
            )
            return 2
        name = argv[i + 1]
        del argv[i : i + 2]
    return run_predictor_node(name, argv)


if __name__ == '__main__':
    sys.exit(main())
