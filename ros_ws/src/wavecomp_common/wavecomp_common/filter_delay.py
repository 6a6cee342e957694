"""The filter's delay schedule: how a redesign of the H-infinity filter reaches the lead time.

The controller shifts the forecast by its lead time τ, of which the filter's delay over the wave
band is one part (DESIGN.md §6a). When the filter re-designs itself online (adaptive ω0) that
delay changes. To keep lockstep runs bit-identical the change is *announced* ahead of the sample
where it takes effect: the filter publishes a :class:`DelayChange` on ``FILTER_DELAY`` (a
``diagnostic_msgs/DiagnosticArray``, reliable, transient local) ``adapt_announce_s`` before its
output starts to cross-fade to the new design, and the controller applies exactly the same
schedule (:func:`scheduled_delay_s`) to the stamps of the forecasts it samples. Pure Python, no
rclpy (the message helpers take and build plain message objects).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

#: status name of a delay announcement inside the DiagnosticArray
STATUS_NAME = 'hinf_filter: delay change'
_KEYS = ('channel', 't_start_ns', 'blend_ns', 'old_delay_ns', 'new_delay_ns', 'omega0_rad_s')


class DelayChange(NamedTuple):
    """A redesign of one channel: from ``t_start_s`` the output cross-fades linearly from the old
    filter (delay ``old_delay_s``) to the new one (``new_delay_s``) over ``blend_s``.

    Times are the filter's input stamps [s of sim time]; delays [s]; ω0 [rad/s] of the new design.
    """

    channel: int
    t_start_s: float
    blend_s: float
    old_delay_s: float
    new_delay_s: float
    omega0_rad_s: float


def scheduled_delay_s(base_s: float, events: Sequence[DelayChange], t_s: float) -> float:
    """Filter delay in force at stamp ``t_s`` [s] of one channel: ``base_s`` then the changes.

    Linear in time across each cross-fade (the output is the linear blend of the two filters, so
    its delay moves from the old to the new one). ``events`` are in announcement order.
    """
    d = base_s
    for ev in events:
        if t_s < ev.t_start_s:
            break
        lam = 1.0 if ev.blend_s <= 0.0 else min(1.0, (t_s - ev.t_start_s) / ev.blend_s)
        d = ev.old_delay_s + lam * (ev.new_delay_s - ev.old_delay_s)
    return d


def _ns(s: float) -> int:
    return int(round(s * 1e9))


def fill_status(status: Any, key_value_cls: type, ev: DelayChange, hardware_id: str) -> None:
    """Write ``ev`` into a diagnostic_msgs/DiagnosticStatus (times as integer nanoseconds)."""
    status.name = STATUS_NAME
    status.hardware_id = hardware_id
    status.message = (
        f'channel {ev.channel}: delay {ev.old_delay_s * 1e3:.2f} -> {ev.new_delay_s * 1e3:.2f} ms '
        f'from t={ev.t_start_s:.3f} s over {ev.blend_s:g} s (omega0 {ev.omega0_rad_s:.4f} rad/s)'
    )
    vals = (
        ev.channel,
        _ns(ev.t_start_s),
        _ns(ev.blend_s),
        _ns(ev.old_delay_s),
        _ns(ev.new_delay_s),
    )
    status.values = [key_value_cls(key=k, value=str(v)) for k, v in zip(_KEYS, vals)]
    status.values.append(key_value_cls(key=_KEYS[5], value=repr(float(ev.omega0_rad_s))))


def parse_status(status: Any) -> DelayChange | None:
    """The DelayChange in a DiagnosticStatus, or None if it is not a (valid) announcement."""
    if status.name != STATUS_NAME:
        return None
    kv = {v.key: v.value for v in status.values}
    try:
        ch = int(kv['channel'])
        t0, blend, old, new = (int(kv[k]) * 1e-9 for k in _KEYS[1:5])
        w0 = float(kv['omega0_rad_s'])
    except (KeyError, ValueError):
        return None
    if ch < 0 or blend < 0.0 or old < 0.0 or new < 0.0 or not (new < 2.0 and old < 2.0):
        return None
    return DelayChange(ch, t0, blend, old, new, w0)
