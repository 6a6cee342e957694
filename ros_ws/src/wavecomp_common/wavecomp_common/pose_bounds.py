"""Physical plausibility bounds of a deck pose: the range check every chain input gets (issue 20).

A frozen config mixin: a node config that inherits :class:`PoseBounds` declares the two bounds as
parameters (one declaration, one default for every node that uses them) and gets
:meth:`PoseBounds.out_of_range`. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wavecomp_common.config import param


@dataclass(frozen=True)
class PoseBounds:
    """|x|, |y|, |z| and |roll|, |pitch| of a plausible deck pose (yaw, a heading, is free)."""

    max_abs_position_m: float = param(
        20.0,
        1.0,
        1000.0,
        'm',
        'plausibility bound of an input deck pose: |x|, |y| or |z| above it is refused '
        "(out_of_range) and not taken as that stamp's sample; 20 m is twice the largest heave "
        'travel a wave platform may be given (10 m) and far below a rogue value',
    )
    max_abs_angle_rad: float = param(
        0.8,
        0.05,
        3.2,
        'rad',
        'plausibility bound of an input deck pose: |roll| or |pitch| above it is refused '
        '(out_of_range; yaw, a heading, is not bounded); 0.8 rad (46 deg) is over twice the wave '
        "platform's default 20 deg travel: raise it with wave_platform.angle_max_deg above 45 deg",
    )

    def out_of_range(self, v6: np.ndarray) -> str:
        """Why pose vector ``v6`` [x, y, z, roll, pitch, yaw] (m, rad) is implausible ('' = ok)."""
        pos, ang = np.abs(v6[:3]), np.abs(v6[3:5])
        if np.any(pos > self.max_abs_position_m):
            return f'position {v6[:3].tolist()} m beyond +-{self.max_abs_position_m} m'
        if np.any(ang > self.max_abs_angle_rad):
            return f'roll, pitch {v6[3:5].tolist()} rad beyond +-{self.max_abs_angle_rad} rad'
        return ''
