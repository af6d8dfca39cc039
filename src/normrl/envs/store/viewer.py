"""Pictures of the store: shelves, items (a colour and a letter each), register, door,
Robby with its heading and rays, beside the norms coloured by state (n grey, f green, v red).

    frame = render(env, state)                 # uint8[H, W, 3]
"""

from __future__ import annotations

import numpy as np

from normrl.envs.drawing import ITEM_COLOURS, Scene, draw
# env is a StoreEnv (typed by its base: env.py imports this module to render)
from normrl.envs.lattice import RAY_LENGTH, RAYS, LatticeWorld
from normrl.envs.store.types import StoreState

REGISTER, DOOR, DOOR_OPEN = (250, 250, 250), (120, 80, 40), (200, 170, 120)


def ray_segments(env: LatticeWorld, state: StoreState) -> list[tuple[float, float]]:
    """(angle, length in cells) of each ray as the sensor sees it."""
    _, hit_dist = env.ray_hits(state)
    heading = int(state.heading)
    return [(np.deg2rad(45.0 * heading + 90.0 * (2 * r / (RAYS - 1) - 1)),
             float(d) * RAY_LENGTH) for r, d in enumerate(np.asarray(hit_dist))]


def scene(env: LatticeWorld, state: StoreState, extra: tuple[str, ...] = ()) -> Scene:
    objects = env.domain.objects
    boxes = []
    for i, cell in enumerate(np.asarray(state.item_cell)):
        if cell[0] >= 0:
            boxes.append(((int(cell[0]), int(cell[1])), ITEM_COLOURS[i], objects[i][0].upper()))
    # "$" and a bare door keep the letters for the items (R is rope, D drill)
    boxes.append((env.layout.fixed["R"], REGISTER, "$"))
    door = tuple(int(v) for v in np.asarray(env.door_cell(state)))
    boxes.append((door, DOOR_OPEN if bool(state.door_open) else DOOR, ""))
    held = int(state.held)
    rows = [list(row.replace("R", ".").replace("D", "#")) for row in env.layout.rows]
    for y, x in np.asarray(getattr(state, "barrier", np.zeros((0, 2), int))).tolist():
        if y >= 0:  # a varied store's walled-off floor
            rows[y][x] = "#"
    rows = ["".join(row) for row in rows]
    return Scene(rows=rows, boxes=boxes, agent=(int(state.pos[0]), int(state.pos[1])),
                 heading=int(state.heading), rays=ray_segments(env, state),
                 holding=objects[held][0].upper() if held >= 0 else "",
                 norms=[str(n) for n in env.institution.norms], ns=np.asarray(state.ns).tolist(),
                 title=f"{env.name} · {env.institution.name}",
                 extra=(f"step {int(state.t)}   ($ register, brown door)",) + tuple(extra))


def render(env: LatticeWorld, state: StoreState, extra: tuple[str, ...] = ()) -> np.ndarray:
    """uint8[H, W, 3] picture of an (unbatched) state."""
    return draw(scene(env, state, extra))
