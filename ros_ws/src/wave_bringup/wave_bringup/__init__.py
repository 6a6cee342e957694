"""The orchestrator and its tools: the `wavecomp` CLI, the run's node graph (graph, orchestrator,
monitor, stop), the MCAP recorder and bag library (bag/), replay and replay-predict, reports
(report/), campaigns (compare), benchmarks and soak runs.

May import every wavecomp package; no other package imports it.

Importing the package sets ``OPENBLAS_NUM_THREADS=1`` (unless already set) before numpy loads,
as wave_predictor does for the nodes: the offline tools (predict-bench, predict-eval, the league,
chain-eval, in-process graphs) run the nodes' predictors, whose tiny matrices a second BLAS thread
only slows down. (The league's batch references, an 18 000 × 600 least squares at 20 Hz, lose a
little speed to it.) Without it, ``wavecomp predict-bench`` timed fft_kalman's DARE and
least-squares refits with two BLAS threads (numpy is loaded by wave_bringup before wave_predictor),
which the predictor node never does.
"""

from __future__ import annotations

import os as _os

_os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
