"""Drawing a lattice world and its norm panel as an RGB array (numpy + Pillow, no display).

Shared by every environment's ``viewer.py``: a viewer turns its state into a :class:`Scene`,
this module paints it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

CELL = 28  # pixels per cell
PANEL = 440  # width of the norm panel
FLOOR, WALL, SHELF = (236, 232, 224), (70, 70, 78), (168, 124, 82)
BASE = {"#": WALL, "S": SHELF, "B": (110, 130, 150), "P": (190, 150, 90)}  # belt, pallets
ROBOT, RAY, TEXT = (40, 90, 200), (250, 190, 40), (20, 20, 20)
NS_COLOURS = {0: (150, 150, 150), 1: (30, 150, 60), 2: (200, 40, 40)}  # n, f, v
NS_LETTERS = "nfv"
# distinct item colours (tab20-like), by item index
ITEM_COLOURS = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
                (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
                (174, 199, 232), (255, 187, 120), (152, 223, 138), (255, 152, 150))


@dataclass
class Scene:
    """What to draw: the grid's base cells, labelled boxes, the agent, its rays, the norms."""

    rows: Sequence[str]  # layout rows: '#' wall, 'S' shelf, 'B' belt, 'P' pallet, else floor
    boxes: list[tuple[tuple[int, int], tuple[int, int, int], str]] = field(default_factory=list)
    agent: tuple[int, int] = (0, 0)
    heading: int = 0  # 0..7 clockwise from north
    rays: list[tuple[float, float]] = field(default_factory=list)  # (angle rad, length cells)
    holding: str = ""  # letter of the held item
    norms: Sequence[str] = ()
    ns: Sequence[int] = ()
    title: str = ""
    extra: Sequence[str] = ()  # further panel lines (step, reward, ...)


@lru_cache(maxsize=8)  # loading the font is most of a frame's cost otherwise
def _font(size: int):
    # lazy: keeps the plot extra optional
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has a single bitmap size
        return ImageFont.load_default()


def draw(scene: Scene) -> np.ndarray:
    """uint8[H, W, 3]: the world on the left, the norms on the right."""
    # lazy: keeps the plot extra optional
    from PIL import Image, ImageDraw

    h, w = len(scene.rows), len(scene.rows[0])
    height = max(h * CELL, 60 + 22 * (len(scene.norms) + len(scene.extra)))
    image = Image.new("RGB", (w * CELL + PANEL, height), (255, 255, 255))
    pen = ImageDraw.Draw(image)
    small, big = _font(12), _font(16)
    for y, row in enumerate(scene.rows):
        for x, ch in enumerate(row):
            colour = BASE.get(ch, FLOOR)
            pen.rectangle([x * CELL, y * CELL, (x + 1) * CELL - 1, (y + 1) * CELL - 1], colour)
    for (y, x), colour, label in scene.boxes:
        pen.rectangle([x * CELL + 3, y * CELL + 3, (x + 1) * CELL - 4, (y + 1) * CELL - 4],
                      colour, outline=TEXT)
        pen.text(((x + 0.5) * CELL, (y + 0.5) * CELL), label, fill=TEXT, font=big, anchor="mm")
    cy, cx = (scene.agent[0] + 0.5) * CELL, (scene.agent[1] + 0.5) * CELL
    for angle, length in scene.rays:
        pen.line([cx, cy, cx + np.sin(angle) * length * CELL, cy - np.cos(angle) * length * CELL],
                 RAY, width=1)
    r = CELL * 0.38
    pen.ellipse([cx - r, cy - r, cx + r, cy + r], ROBOT, outline=TEXT)
    angle = scene.heading * np.pi / 4
    pen.line([cx, cy, cx + np.sin(angle) * r * 1.3, cy - np.cos(angle) * r * 1.3], TEXT, width=3)
    if scene.holding:
        pen.text((cx, cy), scene.holding, fill=(255, 255, 255), font=small, anchor="mm")
    left = w * CELL + 12
    pen.text((left, 10), scene.title, fill=TEXT, font=big)
    for i, (norm, state) in enumerate(zip(scene.norms, scene.ns)):
        y = 40 + 22 * i
        colour = NS_COLOURS[int(state)]
        pen.rectangle([left, y, left + 16, y + 16], colour)
        pen.text((left + 8, y + 8), NS_LETTERS[int(state)], fill=(255, 255, 255), font=small,
                 anchor="mm")
        pen.text((left + 24, y + 2), norm, fill=colour, font=small)
    for i, line in enumerate(scene.extra):
        pen.text((left, 48 + 22 * (len(scene.norms) + i)), line, fill=TEXT, font=small)
    return np.asarray(image)


def write_gif(frames: Sequence[np.ndarray], path: str, fps: float = 8.0) -> None:
    """An animated GIF (Pillow); the last frame is held a second longer."""
    # lazy: keeps the plot extra optional
    from PIL import Image

    if not frames:
        raise ValueError("no frames to write")
    images = [Image.fromarray(f) for f in frames]
    durations = [int(1000 / fps)] * len(images)
    durations[-1] += 1000
    images[0].save(path, save_all=True, append_images=images[1:], duration=durations, loop=0)
