"""A stick-figure animation of a run's arm, written as a GIF with pillow.

Frames are taken at ``fps`` frames per second of simulated time; frame ``j`` shows the
logged ``q`` at the log time closest to :math:`t_0 + j / \\mathrm{fps}`, drawn from the link
frames of :mod:`.arm` projected on the view plane (x right, y up), with the joint target as
a grey ghost and the tool point's path so far; a contact on the arm shows its point, its
wall and an arrow for its logged force.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from .arm import Arm

SIZE = 480
_LINK, _JOINT, _GHOST, _TRAIL = (31, 119, 180), (20, 20, 20), (190, 190, 190), (255, 127, 14)
_WALL, _FORCE = (90, 90, 90), (214, 39, 40)


def frame_indices(time: np.ndarray, fps: float) -> np.ndarray:
    """Log indices closest to the frame times ``t_0, t_0 + 1/fps, ... <= t_end``."""
    times = np.arange(time[0], time[-1] + 0.5 / fps, 1.0 / fps)
    right = np.clip(np.searchsorted(time, times), 1, len(time) - 1)
    left = right - 1
    return np.where(times - time[left] <= time[right] - times, left, right)


def to_pixels(points: np.ndarray, reach: float, size: int = SIZE) -> np.ndarray:
    """World x, y (m) to pixel columns and rows, the base in the centre, ``1.1 reach``
    to each border."""
    half = 1.1 * reach
    return np.stack([(points[..., 0] + half) / (2 * half) * size,
                     (half - points[..., 1]) / (2 * half) * size], axis=-1)


def _polyline(draw: ImageDraw.ImageDraw, pixels: np.ndarray, colour, width: int) -> None:
    draw.line([tuple(p) for p in pixels], fill=colour, width=width, joint="curve")


def _draw_wall(draw: ImageDraw.ImageDraw, arm: Arm) -> None:
    """The contact's wall as a thick line along its surface (nothing without a wall)."""
    if arm.contact is None or arm.contact.wall is None:
        return
    position, normal = arm.contact.wall
    along = np.array([-normal[1], normal[0]]) * 2 * arm.reach
    ends = np.array([[*(position - along), 0], [*(position + along), 0]])
    _polyline(draw, to_pixels(ends, arm.reach), _WALL, 5)


def _draw_contact(draw: ImageDraw.ImageDraw, arm: Arm, point: np.ndarray, k: int) -> None:
    """The contact point and the force on the arm as an arrow, 0.3 reach long at the
    largest logged force."""
    c = arm.contact
    x, y = to_pixels(point, arm.reach)
    draw.ellipse([x - 6, y - 6, x + 6, y + 6], fill=_FORCE)
    if c.force is None or not np.any(c.force):
        return
    force = c.force[k]
    if not np.any(force):
        return
    tip = point[:2] + force / np.abs(c.force).max() * 0.3 * arm.reach
    (x1, y1), = to_pixels(np.array([[*tip, 0]]), arm.reach)
    draw.line([(x, y), (x1, y1)], fill=_FORCE, width=3)
    back = np.array([x - x1, y - y1]) / max(np.hypot(x - x1, y - y1), 1e-9) * 12
    for turn in (0.5, -0.5):
        rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
        bx, by = np.array([x1, y1]) + rot @ back
        draw.line([(x1, y1), (bx, by)], fill=_FORCE, width=3)


def draw_frames(arm: Arm, time: np.ndarray, fps: float) -> list[Image.Image]:
    """One picture per frame time (see the module's description)."""
    indices = frame_indices(time, fps)
    frames = to_pixels(arm.frames(arm.q[indices]), arm.reach)
    ghost = None if arm.q_target is None else to_pixels(arm.frames(arm.q_target)[0], arm.reach)
    contact = None if arm.contact is None else arm.contact_points(arm.q[indices])
    pictures = []
    for j, (k, pixels) in enumerate(zip(indices, frames)):
        image = Image.new("RGB", (SIZE, SIZE), "white")
        draw = ImageDraw.Draw(image)
        draw.line([(0, SIZE / 2), (SIZE, SIZE / 2)], fill=(235, 235, 235))
        draw.line([(SIZE / 2, 0), (SIZE / 2, SIZE)], fill=(235, 235, 235))
        _draw_wall(draw, arm)
        if ghost is not None:
            _polyline(draw, ghost, _GHOST, 4)
        if j:
            _polyline(draw, frames[: j + 1, -1], _TRAIL, 2)
        _polyline(draw, pixels, _LINK, 7)
        if arm.contact is not None:
            _draw_contact(draw, arm, contact[j], k)
        for x, y in pixels[:-1]:
            draw.ellipse([x - 5, y - 5, x + 5, y + 5], fill=_JOINT)
        label = f"{arm.block}   t = {time[k]:.2f} s"
        if arm.contact is not None and arm.contact.force is not None:
            label += f"   |F| = {np.linalg.norm(arm.contact.force[k]):.1f} N"
        draw.text((10, 10), label, fill=(0, 0, 0))
        pictures.append(image)
    return pictures


def write_gif(arm: Arm, time: np.ndarray, path, fps: float = 25.0) -> int:
    """Write the animation to ``path``; return the number of frames."""
    pictures = draw_frames(arm, time, fps)
    pictures[0].save(path, save_all=True, append_images=pictures[1:], loop=0,
                     duration=int(round(1000 / fps)), optimize=False)
    return len(pictures)
