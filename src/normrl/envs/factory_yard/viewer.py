"""Pictures of the factory yard: belt with boxes (1, 2, 3), pallets, hatch, gate, Forky with
its heading and rays, beside the norms coloured by state."""

from __future__ import annotations

import numpy as np

from normrl.envs.drawing import ITEM_COLOURS, Scene, draw
from normrl.envs.factory_yard.types import FactoryState
# env is a FactoryYardEnv (typed by its base: env.py imports this module to render)
from normrl.envs.lattice import RAY_LENGTH, RAYS, LatticeWorld

HATCH, GATE, GATE_OPEN = (250, 250, 250), (120, 80, 40), (200, 170, 120)


def render(env: LatticeWorld, state: FactoryState, extra: tuple[str, ...] = ()) -> np.ndarray:
    boxes = np.asarray(env.belt_boxes(state))
    cells = [((int(y), int(x)), ITEM_COLOURS[k - 1], str(k))
             for (y, x), k in zip(np.asarray(env._belt), boxes) if k > 0]
    cells.append((env.layout.fixed["H"], HATCH, "H"))
    cells.append((env.layout.fixed["G"], GATE_OPEN if bool(state.gate_open) else GATE, ""))
    _, hit_dist = env._ray_hits(state)
    heading = int(state.heading)
    rays = [(np.deg2rad(45.0 * heading + 90.0 * (2 * r / (RAYS - 1) - 1)), float(d) * RAY_LENGTH)
            for r, d in enumerate(np.asarray(hit_dist))]
    rows = [row.replace("H", ".").replace("G", "#") for row in env.layout.rows]
    held = int(state.held)
    return draw(Scene(rows=rows, boxes=cells, agent=(int(state.pos[0]), int(state.pos[1])),
                      heading=heading, rays=rays, holding=str(held + 1) if held >= 0 else "",
                      norms=[str(n) for n in env.institution.norms],
                      ns=np.asarray(state.ns).tolist(),
                      title=f"{env.name} · {env.institution.name}",
                      extra=(f"step {int(state.t)}{'  (busy)' if bool(state.busy) else ''}",)
                      + tuple(extra)))
