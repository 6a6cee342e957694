"""TinyRenderer frames of the platform re-posed from the bag: ``motion.gif`` and ``frames.png``.

A fresh :class:`wave_sim.world.SimWorld` (PyBullet, no GUI) is re-posed at the recorded deck
and pad poses and rendered; the contact sheet is drawn with the figures' helpers.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from stewart_controller.compensation import platform_pose_in_deck
from wave_sim.world import SimWorld, WorldError

from .analysis import DEG
from .figures import new_figure, save_figure
from .run import RunData


def frame_times(run: RunData, n_gif: int = 40, gif_s: float = 10.0) -> np.ndarray:
    """Times of the GIF frames: ``n_gif`` evenly over ``gif_s`` starting at the warm-up end
    (or where the recorded deck and pad both exist)."""
    s = run.series
    t0 = max(float(s['true_t'][0]), float(s['plat_t'][0]))
    t1 = min(float(s['true_t'][-1]), float(s['plat_t'][-1]))
    start = min(max(t0, float(run.cfg.run.warmup_s)), t1)
    end = min(t1, start + gif_s)
    if run.cfg.run.scenario == 'step':  # show the step itself
        start = max(t0, min(run.cfg.run.step_time_s - 1.0, t1))
        end = min(t1, start + gif_s)
    return np.linspace(start, end, n_gif)


def render_frames(
    run: RunData,
    out_dir: Path,
    n_gif: int = 40,
    n_sheet: int = 4,
    size: tuple[int, int] = (320, 240),
) -> dict[str, Any]:
    """TinyRenderer frames of the platform at recorded poses: ``motion.gif`` and ``frames.png``.

    A fresh :class:`wave_sim.world.SimWorld` is re-posed at each time with
    ``reset(deck_hrp, q)``: deck_hrp = the recorded true deck [heave, roll, pitch], q = the
    recorded pad pose in the deck frame (T_world_deck⁻¹ · T_world_pad). Frames whose pose the
    rig cannot take (outside the wave-platform range or the leg stroke) are skipped and counted.
    """
    from PIL import Image, ImageDraw  # lazy: PIL only for the frames (optional: --no-frames)

    s, cfg = run.series, run.cfg
    times = frame_times(run, n_gif)
    deck = np.column_stack([np.interp(times, s['true_t'], s['true'][:, i]) for i in range(6)])
    pad = np.column_stack([np.interp(times, s['plat_t'], s['plat'][:, i]) for i in range(6)])
    images: list[np.ndarray] = []
    used: list[float] = []
    skipped = 0
    with SimWorld(dataclasses.replace(cfg.world, gui=False), cfg.geometry) as world:
        for k, t in enumerate(times):
            q = platform_pose_in_deck(deck[k], pad[k])
            try:
                world.reset(deck[k, [2, 3, 4]], q)
            except WorldError:
                skipped += 1
                continue
            img = Image.fromarray(world.render(*size))
            draw = ImageDraw.Draw(img)
            draw.text(
                (6, 4),
                f't = {t:6.2f} s   deck heave {deck[k, 2]:+.2f} m  roll {deck[k, 3] * DEG:+.1f}°  '
                f'pitch {deck[k, 4] * DEG:+.1f}°',
                fill=(0, 0, 0),
            )
            draw.text(
                (6, 16),
                f'pad heave {pad[k, 2] - cfg.controller.pad_height_m:+.3f} m  '
                f'roll {pad[k, 3] * DEG:+.2f}°  pitch {pad[k, 4] * DEG:+.2f}°',
                fill=(0, 0, 0),
            )
            images.append(np.asarray(img))
            used.append(float(t))
    out: dict[str, Any] = {'frame_times_s': np.array(used), 'skipped_frames': skipped, 'files': []}
    if not images:
        return out
    dt = float(times[1] - times[0]) if len(times) > 1 else 0.1
    gif = out_dir / 'motion.gif'
    pil = [Image.fromarray(im) for im in images]
    pil[0].save(
        gif, save_all=True, append_images=pil[1:], duration=max(20, int(round(dt * 1000))), loop=0
    )
    pick = np.unique(np.linspace(0, len(images) - 1, min(n_sheet, len(images))).round().astype(int))
    fig, ax = new_figure(1, len(pick), size=(3.2 * len(pick), 2.9))
    for j, k in enumerate(pick):
        ax[0, j].imshow(images[k])
        ax[0, j].set_title(f't = {used[k]:.2f} s', fontsize=9)
        ax[0, j].axis('off')
    fig.suptitle('Platform re-posed from the bag (TinyRenderer); the camera follows the pad')
    save_figure(fig, out_dir / 'frames.png')
    out['files'] = ['frames.png', 'motion.gif']
    out['sheet_times_s'] = np.array([used[k] for k in pick])
    return out
