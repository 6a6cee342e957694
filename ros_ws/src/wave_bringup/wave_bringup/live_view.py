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

``python -m wave_bringup.live_view layout`` prints the Foxglove layout of docs/foxglove/.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from stewart_controller.geometry import StewartGeometry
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
    short, not plain CDR, or the time is before the epoch (negative).
    """
    if len(data) < 12 or data[0] != 0:
        return None
    if data[1] == 1:
        sec, nsec = _TIME.unpack_from(data, 4)
    elif data[1] == 0:
        sec, nsec = _TIME_BE.unpack_from(data, 4)
    else:
        return None
    if nsec >= 1_000_000_000 or sec < 0:  # not a time; a log time is unsigned
        return None
    return sec * 1_000_000_000 + nsec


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
    """What the scene draws, from the Stewart geometry: joint centres in their frames (6, 3)
    [m], the pad, and the legs' limits."""

    base_points: np.ndarray
    top_points: np.ndarray
    pad_size_m: float
    pad_thickness_m: float
    leg_min_m: float
    leg_max_m: float
    leg_speed_max_mps: float

    @classmethod
    def from_stewart(cls, g: StewartGeometry) -> SceneGeometry:
        return cls(
            base_points=np.asarray(g.base_points()),
            top_points=np.asarray(g.top_points()),
            pad_size_m=float(g.pad_size_m),
            pad_thickness_m=float(g.pad_thickness_m),
            leg_min_m=float(g.leg_min_m),
            leg_max_m=float(g.leg_max_m),
            leg_speed_max_mps=float(g.leg_speed_max_mps),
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


def geometry_of_run(bag: str | os.PathLike[str]) -> dict[str, Any]:
    """``geometry.*`` parameters from the ``config.yaml`` of the run a bag belongs to (the bag's
    directory, or the directory of an .mcap file); empty (the default geometry) without one."""
    path = Path(bag)
    run_dir = path if path.is_dir() else path.parent
    try:
        data = yaml.safe_load((run_dir / 'config.yaml').read_text()) or {}
    except (OSError, yaml.YAMLError):
        return {}
    geom = data.get('geometry') if isinstance(data, dict) else None
    if not isinstance(geom, dict):
        return {}
    known = set(StewartGeometry.__dataclass_fields__)
    return {f'geometry.{k}': v for k, v in geom.items() if k in known}


# ---- a picture of the scene ------------------------------------------------------------------


def decode_protobuf(msg: object) -> object:
    """A foxglove SDK message (SceneUpdate, FrameTransforms) decoded through the protobuf schema
    it advertises, as a Foxglove client decodes it (google.protobuf message)."""
    from google.protobuf import descriptor_pb2, descriptor_pool  # lazy: pictures and tests only
    from google.protobuf.message_factory import GetMessageClass  # lazy: as above

    schema = type(msg).get_schema()  # type: ignore[attr-defined]
    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(fd)
    out = GetMessageClass(pool.FindMessageTypeByName(schema.name))()
    out.ParseFromString(msg.encode())  # type: ignore[attr-defined]
    return out


def scene_input_from_bag(bag: str, at_s: float) -> SceneInput:
    """The scene's inputs at ``at_s`` seconds after the bag's first message (the newest sample
    of each input at or before it)."""
    from rclpy.serialization import deserialize_message  # lazy: pictures only

    from wave_bringup.bag.msgdefs import message_class  # lazy: as above
    from wave_bringup.bag.reader import bag_info, read_messages  # lazy: as above

    info = bag_info(bag)
    end = info.start_ns + int(round(at_s * 1e9))
    latest: dict[str, bytes] = {}
    for m in read_messages(bag, topics=list(SCENE_INPUTS), start_ns=info.start_ns):
        if m.log_time > end:
            break
        latest[m.topic] = m.data
    missing = sorted(set(SCENE_INPUTS) - set(latest))
    if missing:
        raise LiveViewError(f'{bag}: nothing on {", ".join(missing)} by {at_s:g} s')
    msgs = {t: deserialize_message(d, message_class(LIVE_TOPICS[t])) for t, d in latest.items()}

    def pose(ps: Any) -> PoseSample:
        p, o = ps.pose.position, ps.pose.orientation
        stamp = ps.header.stamp.sec * 1_000_000_000 + ps.header.stamp.nanosec
        return PoseSample((p.x, p.y, p.z), (o.x, o.y, o.z, o.w), stamp)

    js = msgs['/stewart/joint_states']
    return SceneInput(
        deck=pose(msgs['/deck/pose_true']),
        platform=pose(msgs['/platform/pose']),
        leg_lengths_m=tuple(js.position),
        leg_velocities_mps=tuple(js.velocity),
        predicted=tuple(pose(ps) for ps in msgs['/deck/pose_predicted'].poses),
    )


def render_scene(scene_pb: Any, tf_pb: Any, path: Path, title: str = '') -> None:
    """Draw a decoded SceneUpdate (cubes, lines, spheres; each entity in its frame, placed with
    the decoded FrameTransforms) in 3D with matplotlib, to ``path`` (PNG)."""
    import matplotlib  # lazy: pictures only

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # lazy: as above
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # lazy: as above

    frames = {FRAME_WORLD: (np.zeros(3), Rotation.identity())}
    for t in tf_pb.transforms:
        q = t.rotation
        frames[t.child_frame_id] = (
            np.array([t.translation.x, t.translation.y, t.translation.z]),
            Rotation.from_quat([q.x, q.y, q.z, q.w]),
        )

    def to_world(frame: str, pose: Any, pts: np.ndarray) -> np.ndarray:
        o, p = pose.orientation, pose.position
        q = [o.x, o.y, o.z, o.w] if (o.x, o.y, o.z, o.w) != (0, 0, 0, 0) else [0, 0, 0, 1]
        local = Rotation.from_quat(q).apply(pts) + [p.x, p.y, p.z]
        origin, rot = frames[frame]
        return rot.apply(local) + origin

    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection='3d')
    corners = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    for e in scene_pb.entities:
        for c in e.cubes:
            size = np.array([c.size.x, c.size.y, c.size.z])
            w = to_world(e.frame_id, c.pose, corners * size)
            # see-through plates (matplotlib sorts depth per polygon): the legs stay visible
            poly = Poly3DCollection([w[f] for f in faces], alpha=min(0.45, c.color.a))
            poly.set_facecolor((c.color.r, c.color.g, c.color.b))
            poly.set_edgecolor((c.color.r * 0.6, c.color.g * 0.6, c.color.b * 0.6, 0.8))
            ax.add_collection3d(poly)
        for line in e.lines:
            pts = np.array([[p.x, p.y, p.z] for p in line.points])
            pts = to_world(e.frame_id, line.pose, pts)
            if line.type == 2:  # LINE_LIST: point pairs, a colour per point
                for k in range(0, len(pts) - 1, 2):
                    col = line.colors[k] if len(line.colors) > k else line.color
                    ax.plot(*pts[k : k + 2].T, color=(col.r, col.g, col.b), linewidth=4)
            else:
                col = line.color
                ax.plot(*pts.T, color=(col.r, col.g, col.b), linewidth=2)
        for sph in e.spheres:
            w = to_world(e.frame_id, sph.pose, np.zeros((1, 3)))
            ax.scatter(*w.T, color=(sph.color.r, sph.color.g, sph.color.b), s=12)
    ax.set_xlim(-4, 4)
    ax.set_ylim(-4, 4)
    ax.set_zlim(-1.5, 4.5)
    ax.set_box_aspect((8, 8, 6))
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.view_init(elev=8, azim=-60)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='python -m wave_bringup.live_view',
        description='The live view\'s layout and pictures. `layout` prints the Foxglove layout '
        '(docs/foxglove/wavecomp_live.json); `picture BAG` draws the 3D scene the live view would '
        'stream at --at S of a recorded run (from the decoded SceneUpdate, with matplotlib).',
    )
    sub = p.add_subparsers(dest='what', required=True)
    sub.add_parser('layout', help='print the Foxglove layout (JSON)')
    pic = sub.add_parser('picture', help='draw the scene of a recorded run at one moment')
    pic.add_argument('bag', help='a run directory (bag and config.yaml)')
    pic.add_argument('--at', type=float, default=30.0, help='seconds after the start (default 30)')
    pic.add_argument('--out', type=Path, default=Path('scene.png'), help='PNG to write')
    args = p.parse_args(argv)
    if args.what == 'layout':
        sys.stdout.write(layout_json())
        return 0

    geometry = {k.removeprefix('geometry.'): v for k, v in geometry_of_run(args.bag).items()}
    scene = SceneGeometry.from_stewart(StewartGeometry(**geometry))
    try:
        inp = scene_input_from_bag(args.bag, args.at)
    except (LiveViewError, ValueError) as exc:
        print(f'live_view picture: {exc}', file=sys.stderr)
        return 2
    tf = frame_transforms(inp)
    render_scene(
        decode_protobuf(scene_update(scene, inp)),
        decode_protobuf(tf),
        args.out,
        f'{SCENE_TOPIC} at t = {inp.stamp_ns / 1e9:.2f} s (legs: green mid-stroke, red at a limit)',
    )
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
