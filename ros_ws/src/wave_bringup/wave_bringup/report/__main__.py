"""``python -m wave_bringup.report RUN_DIR``: the same as ``wavecomp report RUN_DIR``."""

from __future__ import annotations

from .cli import report_main

raise SystemExit(report_main())
