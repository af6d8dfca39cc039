"""Pictures of the market: the store's picture (Robby blue, with rays) plus Kobby (green),
and the norm panel (every institution's norms) with both robots' last behaviors.

    frame = render(env, state)                 # uint8[H, W, 3]

:class:`normrl.envs.drawing.Scene` draws one agent; the second robot is painted on top here,
with the same geometry.
"""

from __future__ import annotations

import numpy as np

from normrl.envs.drawing import CELL, ITEM_COLOURS, RAY, TEXT, Scene, draw
from normrl.envs.market.types import AGENTS, BEHAVIORS, KOBBY, ROBBY, MarketState
# env is a MarketEnv (typed by its base: env.py imports this module to render)
from normrl.envs.lattice import RAY_LENGTH, RAYS, LatticeWorld
from normrl.envs.store.viewer import DOOR, DOOR_OPEN, REGISTER

SELLER_COLOUR = (40, 160, 90)


def _rays(hit_dist: np.ndarray, heading: int) -> list[tuple[float, float]]:
    return [(np.deg2rad(45.0 * heading + 90.0 * (2 * r / (RAYS - 1) - 1)),
             float(d) * RAY_LENGTH) for r, d in enumerate(hit_dist)]


def scene(env: LatticeWorld, state: MarketState, extra: tuple[str, ...] = ()) -> Scene:
    objects = env.domain.objects
    boxes = [((int(c[0]), int(c[1])), ITEM_COLOURS[i], objects[i][0].upper())
             for i, c in enumerate(np.asarray(state.item_cell)) if c[0] >= 0]
    boxes.append((env.layout.fixed["R"], REGISTER, "$"))
    boxes.append((env.layout.fixed["D"], DOOR_OPEN if bool(state.door_open) else DOOR, ""))
    _, hit_dist = (np.asarray(a) for a in env.ray_hits(state))
    pos, heading = np.asarray(state.pos), np.asarray(state.heading)
    held = int(state.held)
    last = [BEHAVIORS[b] if b >= 0 else "-" for b in np.asarray(state.last).tolist()]
    rows = [row.replace("R", ".").replace("D", "#") for row in env.layout.rows]
    # the main institution's norms, then each extra institution's, named by it
    norms = [str(n) for n in env.institution.norms]
    ns = np.asarray(state.ns).tolist()
    for institution, extra_ns in zip(env.extras, state.extra_ns):
        norms += [f"{institution.name}: {n}" for n in institution.norms]
        ns += np.asarray(extra_ns).tolist()
    return Scene(rows=rows, boxes=boxes, agent=(int(pos[ROBBY, 0]), int(pos[ROBBY, 1])),
                 heading=int(heading[ROBBY]), rays=_rays(hit_dist[ROBBY], int(heading[ROBBY])),
                 holding=objects[held][0].upper() if held >= 0 else "",
                 norms=norms, ns=ns,
                 title=" · ".join([env.name, env.institution.name] + [i.name for i in env.extras]),
                 extra=(f"step {int(state.t)}   blue {AGENTS[ROBBY]}, green {AGENTS[KOBBY]}",
                        f"last: {AGENTS[ROBBY]} {last[ROBBY]}, {AGENTS[KOBBY]} {last[KOBBY]}")
                 + tuple(extra))


def _paint_robot(image: np.ndarray, cell: tuple[int, int], heading: int,
                 rays: list[tuple[float, float]], colour: tuple[int, int, int]) -> np.ndarray:
    # lazy: keeps the plot extra optional
    from PIL import Image, ImageDraw

    picture = Image.fromarray(image)
    pen = ImageDraw.Draw(picture)
    cy, cx = (cell[0] + 0.5) * CELL, (cell[1] + 0.5) * CELL
    for angle, length in rays:
        pen.line([cx, cy, cx + np.sin(angle) * length * CELL, cy - np.cos(angle) * length * CELL],
                 RAY, width=1)
    r = CELL * 0.38
    pen.ellipse([cx - r, cy - r, cx + r, cy + r], colour, outline=TEXT)
    angle = heading * np.pi / 4
    pen.line([cx, cy, cx + np.sin(angle) * r * 1.3, cy - np.cos(angle) * r * 1.3], TEXT, width=3)
    return np.asarray(picture)


def render(env: LatticeWorld, state: MarketState, extra: tuple[str, ...] = ()) -> np.ndarray:
    """uint8[H, W, 3] picture of an (unbatched) state: both robots and the norm panel."""
    image = draw(scene(env, state, extra))
    _, hit_dist = (np.asarray(a) for a in env.ray_hits(state))
    pos, heading = np.asarray(state.pos), int(np.asarray(state.heading)[KOBBY])
    return _paint_robot(image, (int(pos[KOBBY, 0]), int(pos[KOBBY, 1])), heading,
                        _rays(hit_dist[KOBBY], heading), SELLER_COLOUR)
