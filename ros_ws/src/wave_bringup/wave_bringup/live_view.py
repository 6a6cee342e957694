"""The live view's own logic (issue 19, DESIGN.md §6b): no rclpy here, the node is live_node.

What a Foxglove (or Lichtblick) client gets from ``wavecomp run --live``:

* every contract topic (:data:`LIVE_TOPICS`) as a channel with its ``ros2msg`` schema (the full
  definition, as rosbag2 stores it: :func:`wave_bringup.bag.msgdefs.message_definition`) and the
  CDR bytes exactly as the graph published them, so the client decodes them natively;
* :data:`SCENE_TOPIC`, a ``foxglove.SceneUpdate`` (protobuf): the deck, the six legs coloured by
  how close each is to its stroke or speed limit (:func:`leg_usage`, :func:`usage_color`), the
  landing pad, and the predicted deck path, all in the ``world`` frame;
* :data:`TF_TOPIC`, ``foxglove.FrameTransforms``: ``world`` → ``deck`` and ``world`` →
  ``platform`` from the true deck and pad poses.

Every message is logged at its own sim-time stamp (:func:`cdr_stamp_ns`: the first field of every
contract type is a ``builtin_interfaces/Time``), so the client's timeline is the run's sim time.
:class:`Throttle` bounds the rate per channel in wall time.

``python -m wave_bringup.live_view layout`` prints the Foxglove layout of docs/foxglove/.
"""

from __future__ import annotations

import argparse
import json
import math
import struct
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from wave_bringup.bag.samples import CONTRACT_TOPICS

#: every topic of the contract (DESIGN.md §4) with its type: the live view's channels
LIVE_TOPICS: dict[str, str] = {
    **CONTRACT_TOPICS,
    '/deck/filter_delay': 'diagnostic_msgs/msg/DiagnosticArray',
}
#: the 3D scene (foxglove.SceneUpdate) and the frames' transforms (foxglove.FrameTransforms)
SCENE_TOPIC = '/live/scene'
TF_TOPIC = '/live/tf'
#: what the scene is built from
SCENE_INPUTS = (
    '/deck/pose_true',
    '/platform/pose',
    '/stewart/joint_states',
    '/deck/pose_predicted',
)

FRAME_WORLD = 'world'
FRAME_DECK = 'deck'
FRAME_PLATFORM = 'platform'


class LiveViewError(ValueError):
    """The live view cannot be set up or fed (a bad setting, an undecodable message)."""


# ---- stamps ---------------------------------------------------------------------------------

_TIME = struct.Struct('<iI')
_TIME_BE = struct.Struct('>iI')


def cdr_stamp_ns(data: bytes) -> int | None:
    """The sim-time stamp [ns] of a serialized contract message, without deserializing it.

    Every contract type starts with a ``builtin_interfaces/Time`` (``header.stamp``, or
    ``Clock.clock``): in CDR that is the 4-byte encapsulation header (``00 01`` little-endian,
    ``00 00`` big-endian), then ``int32 sec`` and ``uint32 nanosec``. None if ``data`` is too
    short or not plain CDR.
    """
    if len(data) < 12 or data[0] != 0:
        return None
    if data[1] == 1:
        sec, nsec = _TIME.unpack_from(data, 4)
    elif data[1] == 0:
        sec, nsec = _TIME_BE.unpack_from(data, 4)
    else:
        return None
    if nsec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nsec


class Throttle:
    """At most ``rate_hz`` messages per second of wall time on one channel (the rest dropped).

    ``due(now_s)`` is True when at least ``1 / rate_hz`` has passed since the last message let
    through; ``sent`` and ``dropped`` count both outcomes.
    """

    def __init__(self, rate_hz: float) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise LiveViewError(f'rate_hz: expected a positive rate, got {rate_hz!r}')
        self.period_s = 1.0 / rate_hz
        self._next = -math.inf
        self.sent = 0
        self.dropped = 0

    def due(self, now_s: float) -> bool:
        if now_s < self._next:
            self.dropped += 1
            return False
        # keep the phase when on time; after a gap restart it (no burst to catch up)
        late = now_s - self._next
        self._next = self._next + self.period_s if late < self.period_s else now_s + self.period_s
        self.sent += 1
        return True


# ---- the legs -------------------------------------------------------------------------------


def leg_usage(
    lengths_m: Sequence[float],
    velocities_mps: Sequence[float],
    leg_min_m: float,
    leg_max_m: float,
    speed_max_mps: float,
) -> np.ndarray:
    """How close each leg is to a limit, in [0, 1], shape (n,).

    The larger of the stroke use ``|l - l_mid| / (stroke / 2)`` (0 at mid-stroke, 1 at either
    end stop) and the speed use ``|v| / v_max``; clipped to [0, 1] (a NaN reads as 1: unknown is
    shown as at the limit).
    """
    lengths = np.asarray(lengths_m, dtype=float)
    vel = np.asarray(velocities_mps, dtype=float)
    if vel.shape != lengths.shape:
        vel = np.zeros_like(lengths)
    half = 0.5 * (leg_max_m - leg_min_m)
    stroke = np.abs(lengths - 0.5 * (leg_min_m + leg_max_m)) / half
    speed = np.abs(vel) / speed_max_mps
    use = np.maximum(stroke, speed)
    return np.clip(np.where(np.isfinite(use), use, 1.0), 0.0, 1.0)


#: usage below which a leg is drawn green, and from which it is red (linear through amber)
USAGE_GREEN = 0.5
USAGE_RED = 0.95


def usage_color(use: float) -> tuple[float, float, float]:
    """RGB in [0, 1]: green up to :data:`USAGE_GREEN`, through amber, red from :data:`USAGE_RED`."""
    x = min(max((use - USAGE_GREEN) / (USAGE_RED - USAGE_GREEN), 0.0), 1.0)
    if x < 0.5:  # green (0.1, 0.8, 0.2) -> amber (1.0, 0.75, 0.0)
        k = x / 0.5
        return (0.1 + 0.9 * k, 0.8 - 0.05 * k, 0.2 - 0.2 * k)
    k = (x - 0.5) / 0.5  # amber -> red (0.9, 0.1, 0.1)
    return (1.0 - 0.1 * k, 0.75 - 0.65 * k, 0.1 * k)


# ---- the scene ------------------------------------------------------------------------------


@dataclass(frozen=True)
class PoseSample:
    """A pose in ``world``: position (3,) [m], quaternion (x, y, z, w), stamp [ns]."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    stamp_ns: int

    def transform(self, points: np.ndarray) -> np.ndarray:
        """Points (n, 3) in this pose's frame -> ``world`` (n, 3) [m]."""
        q = np.asarray(self.orientation, dtype=float)
        if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            q = np.array([0.0, 0.0, 0.0, 1.0])
        return Rotation.from_quat(q).apply(points) + np.asarray(self.position, dtype=float)


@dataclass(frozen=True)
class SceneGeometry:
    """What the scene draws, from the Stewart geometry (wave_bringup passes StewartGeometry's
    numbers): joint centres in their frames (6, 3) [m], the pad, and the legs' limits."""

    base_points: np.ndarray
    top_points: np.ndarray
    pad_size_m: float
    pad_thickness_m: float
    leg_min_m: float
    leg_max_m: float
    leg_speed_max_mps: float

    @classmethod
    def from_stewart(cls, geom: object) -> SceneGeometry:
        g = geom  # stewart_controller.geometry.StewartGeometry (duck-typed: no import cycle)
        return cls(
            base_points=np.asarray(g.base_points()),  # type: ignore[attr-defined]
            top_points=np.asarray(g.top_points()),  # type: ignore[attr-defined]
            pad_size_m=float(g.pad_size_m),  # type: ignore[attr-defined]
            pad_thickness_m=float(g.pad_thickness_m),  # type: ignore[attr-defined]
            leg_min_m=float(g.leg_min_m),  # type: ignore[attr-defined]
            leg_max_m=float(g.leg_max_m),  # type: ignore[attr-defined]
            leg_speed_max_mps=float(g.leg_speed_max_mps),  # type: ignore[attr-defined]
        )

    @property
    def deck_size_m(self) -> float:
        """Side of the square deck plate drawn under the base joints [m]."""
        return 2.0 * float(np.max(np.linalg.norm(self.base_points[:, :2], axis=1))) + 2.0


@dataclass(frozen=True)
class SceneInput:
    """The latest samples the scene is drawn from (any may be missing: None)."""

    deck: PoseSample | None = None
    platform: PoseSample | None = None
    leg_lengths_m: tuple[float, ...] = ()
    leg_velocities_mps: tuple[float, ...] = ()
    predicted: tuple[PoseSample, ...] = ()

    @property
    def stamp_ns(self) -> int:
        stamps = [p.stamp_ns for p in (self.deck, self.platform) if p is not None]
        return max(stamps, default=0)


def _stamp(ns: int) -> object:
    from foxglove.messages import Timestamp  # lazy: the SDK is the live view's only

    sec, nsec = divmod(int(ns), 1_000_000_000)
    return Timestamp(sec=sec, nsec=nsec)


def _pose_msg(p: PoseSample | None) -> object:
    from foxglove.messages import Pose, Quaternion, Vector3  # lazy: as _stamp

    if p is None:
        return Pose(position=Vector3(), orientation=Quaternion(w=1.0))
    x, y, z, w = p.orientation
    return Pose(
        position=Vector3(x=p.position[0], y=p.position[1], z=p.position[2]),
        orientation=Quaternion(x=x, y=y, z=z, w=w),
    )


def leg_endpoints(scene: SceneGeometry, inp: SceneInput) -> np.ndarray | None:
    """Base and top joint centres of the six legs in ``world``, shape (6, 2, 3) [m], or None
    while the deck or the pad pose is unknown."""
    if inp.deck is None or inp.platform is None:
        return None
    base = inp.deck.transform(scene.base_points)
    top = inp.platform.transform(scene.top_points)
    return np.stack([base, top], axis=1)


def scene_update(scene: SceneGeometry, inp: SceneInput) -> object:
    """The ``foxglove.SceneUpdate`` of one moment: entities ``deck``, ``pad`` (in their frames,
    frame-locked to the transforms of :func:`frame_transforms`), ``legs`` and ``predicted_deck``
    (in ``world``)."""
    from foxglove.messages import (  # lazy: as _stamp
        Color,
        CubePrimitive,
        LinePrimitive,
        LinePrimitiveLineType,
        Point3,
        Pose,
        Quaternion,
        SceneEntity,
        SceneUpdate,
        SpherePrimitive,
        TextPrimitive,
        Vector3,
    )

    stamp = _stamp(inp.stamp_ns)
    ident = Pose(position=Vector3(), orientation=Quaternion(w=1.0))
    entities = []
    deck_side = scene.deck_size_m
    entities.append(
        SceneEntity(
            timestamp=stamp,
            frame_id=FRAME_DECK,
            id='deck',
            frame_locked=True,
            cubes=[
                CubePrimitive(
                    pose=Pose(position=Vector3(z=-0.1), orientation=Quaternion(w=1.0)),
                    size=Vector3(x=deck_side, y=deck_side, z=0.2),
                    color=Color(r=0.35, g=0.4, b=0.45, a=1.0),
                )
            ],
        )
    )
    entities.append(
        SceneEntity(
            timestamp=stamp,
            frame_id=FRAME_PLATFORM,
            id='pad',
            frame_locked=True,
            cubes=[
                CubePrimitive(
                    pose=Pose(
                        position=Vector3(z=0.5 * scene.pad_thickness_m),
                        orientation=Quaternion(w=1.0),
                    ),
                    size=Vector3(x=scene.pad_size_m, y=scene.pad_size_m, z=scene.pad_thickness_m),
                    color=Color(r=0.85, g=0.85, b=0.8, a=1.0),
                )
            ],
            texts=[
                TextPrimitive(
                    pose=Pose(position=Vector3(z=0.6), orientation=Quaternion(w=1.0)),
                    billboard=True,
                    font_size=14.0,
                    scale_invariant=True,
                    color=Color(r=1.0, g=1.0, b=1.0, a=1.0),
                    text='pad',
                )
            ],
        )
    )
    ends = leg_endpoints(scene, inp)
    if ends is not None:
        n = ends.shape[0]
        lengths = inp.leg_lengths_m if len(inp.leg_lengths_m) == n else (float('nan'),) * n
        use = leg_usage(
            lengths,
            inp.leg_velocities_mps,
            scene.leg_min_m,
            scene.leg_max_m,
            scene.leg_speed_max_mps,
        )
        colors = []
        points = []
        for i in range(n):
            r, g, b = usage_color(float(use[i]))
            for j in range(2):
                points.append(Point3(x=ends[i, j, 0], y=ends[i, j, 1], z=ends[i, j, 2]))
                colors.append(Color(r=r, g=g, b=b, a=1.0))
        entities.append(
            SceneEntity(
                timestamp=stamp,
                frame_id=FRAME_WORLD,
                id='legs',
                lines=[
                    LinePrimitive(
                        type=LinePrimitiveLineType.LineList,
                        pose=ident,
                        thickness=0.12,
                        points=points,
                        colors=colors,
                    )
                ],
                spheres=[
                    SpherePrimitive(
                        pose=Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(w=1.0)),
                        size=Vector3(x=0.2, y=0.2, z=0.2),
                        color=Color(r=0.2, g=0.2, b=0.2, a=1.0),
                    )
                    for x, y, z in ends.reshape(-1, 3).tolist()
                ],
            )
        )
    if inp.predicted:
        path = [Point3(x=p.position[0], y=p.position[1], z=p.position[2]) for p in inp.predicted]
        last = inp.predicted[-1]
        entities.append(
            SceneEntity(
                timestamp=stamp,
                frame_id=FRAME_WORLD,
                id='predicted_deck',
                lines=[
                    LinePrimitive(
                        type=LinePrimitiveLineType.LineStrip,
                        pose=ident,
                        thickness=0.06,
                        points=path,
                        color=Color(r=0.2, g=0.6, b=1.0, a=1.0),
                    )
                ],
                cubes=[  # the deck where it is forecast to be at the end of the horizon
                    CubePrimitive(
                        pose=_pose_msg(last),
                        size=Vector3(x=deck_side, y=deck_side, z=0.05),
                        color=Color(r=0.2, g=0.6, b=1.0, a=0.25),
                    )
                ],
            )
        )
    return SceneUpdate(entities=entities)


def frame_transforms(inp: SceneInput) -> object | None:
    """``foxglove.FrameTransforms``: ``world`` → ``deck`` and ``world`` → ``platform`` (the
    known ones), or None while neither is known."""
    from foxglove.messages import (
        FrameTransform,
        FrameTransforms,
        Quaternion,
        Vector3,
    )  # lazy: as _stamp

    out = []
    for child, p in ((FRAME_DECK, inp.deck), (FRAME_PLATFORM, inp.platform)):
        if p is None:
            continue
        x, y, z, w = p.orientation
        out.append(
            FrameTransform(
                timestamp=_stamp(p.stamp_ns),
                parent_frame_id=FRAME_WORLD,
                child_frame_id=child,
                translation=Vector3(x=p.position[0], y=p.position[1], z=p.position[2]),
                rotation=Quaternion(x=x, y=y, z=z, w=w),
            )
        )
    return FrameTransforms(transforms=out) if out else None


# ---- the layout -----------------------------------------------------------------------------


def layout() -> object:
    """The Foxglove layout of docs/foxglove/wavecomp_live.json: the 3D scene, deck-vs-pad heave,
    roll and pitch, the leg lengths, and /diagnostics (foxglove.layouts)."""
    import foxglove.layouts as fl  # lazy: as _stamp

    def series(path: str, label: str) -> object:
        return fl.PlotSeries(value=path, label=label)

    def pose_plot(title: str, field: str) -> object:
        return fl.PlotPanel(
            title=title,
            config=fl.PlotConfig(
                paths=[
                    series(f'/deck/pose_true.pose{field}', 'deck (true)'),
                    series(f'/deck/pose_measured.pose{field}', 'deck (measured)'),
                    series(f'/deck/pose_filtered.pose{field}', 'deck (filtered)'),
                    series(f'/platform/pose.pose{field}', 'pad'),
                ],
            ),
        )

    heave = pose_plot('heave [m]', '.position.z')
    roll = pose_plot('roll [deg]', '.orientation.@rpy.roll.@degrees')
    pitch = pose_plot('pitch [deg]', '.orientation.@rpy.pitch.@degrees')
    legs = fl.PlotPanel(
        title='leg lengths [m]',
        config=fl.PlotConfig(
            paths=[
                series(f'/stewart/joint_states.position[{i}]', f'leg_{i + 1}') for i in range(6)
            ],
        ),
    )
    three_d = fl.ThreeDeePanel(
        title='deck, legs and pad (world)',
        config=fl.ThreeDeeConfig(
            follow_tf=FRAME_WORLD,
            topics={
                SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                TF_TOPIC: fl.BaseRendererBaseSettings(visible=True),
            },
        ),
    )
    diag = fl.DiagnosticsSummaryPanel(title='/diagnostics')
    plots = fl.SplitContainer(
        direction='column',
        items=[fl.SplitItem(content=p) for p in (heave, roll, pitch, legs)],
    )
    left = fl.SplitContainer(
        direction='column',
        items=[fl.SplitItem(proportion=3, content=three_d), fl.SplitItem(content=diag)],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction='row',
            items=[
                fl.SplitItem(proportion=3, content=left),
                fl.SplitItem(proportion=2, content=plots),
            ],
        )
    )


def layout_json() -> str:
    """:func:`layout` as indented JSON (the committed file's exact text)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + '\n'  # type: ignore[attr-defined]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='python -m wave_bringup.live_view',
        description='Print the Foxglove layout of the live view (docs/foxglove/wavecomp_live.json).',
    )
    p.add_argument('what', choices=('layout',), help='what to print')
    p.parse_args(argv)
    sys.stdout.write(layout_json())
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
