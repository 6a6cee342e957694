"""The orchestrator and its tools: the `wavecomp` CLI, the run's node graph (graph, orchestrator,
monitor, stop), the MCAP recorder and bag library (bag/), replay and replay-predict, reports
(report/), campaigns (compare), benchmarks and soak runs.

May import every wavecomp package; no other package imports it.
"""
