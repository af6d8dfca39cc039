"""The rays of the lattice worlds' observations: which cells each ray crosses, per heading."""

from __future__ import annotations

import numpy as np


def ray_table(max_length: float, rays: int = 7, spread_degrees: float = 90.0):
    """Cells each ray crosses, per heading: ``(offsets int32[8, R, L, 2], dist float32[8, R, L],
    valid bool[8, R, L])``.

    Ray r of heading h points ``45·h + spread·(2r/(R-1) - 1)`` degrees clockwise from north
    (ML-Agents: rays spread evenly across ±spread). Cells are listed in the order the ray enters
    them; where it passes exactly through a cell corner both side cells are listed, so a ray
    never slips between two diagonally touching obstacles.
    """
    per_heading = []
    for heading in range(8):
        per_ray = []
        for r in range(rays):
            angle = np.deg2rad(45.0 * heading + spread_degrees * (2 * r / (rays - 1) - 1))
            dy, dx = -np.cos(angle), np.sin(angle)
            cells: list[tuple[int, int]] = []
            dists: list[float] = []
            prev = (0, 0)
            for s in np.arange(0.01, max_length + 1e-9, 0.01):
                cell = (int(np.floor(0.5 + s * dy + 1e-9)), int(np.floor(0.5 + s * dx + 1e-9)))
                if cell == prev:
                    continue
                if cell[0] != prev[0] and cell[1] != prev[1]:  # through a corner
                    for side in ((cell[0], prev[1]), (prev[0], cell[1])):
                        if side not in cells:
                            cells.append(side)
                            dists.append(float(np.hypot(*side)))
                if cell not in cells:
                    cells.append(cell)
                    dists.append(float(np.hypot(*cell)))
                prev = cell
            per_ray.append((cells, dists))
        per_heading.append(per_ray)
    length = max(len(c) for ray in per_heading for c, _ in ray)
    offsets = np.zeros((8, rays, length, 2), dtype=np.int32)
    dist = np.full((8, rays, length), max_length, dtype=np.float32)
    valid = np.zeros((8, rays, length), dtype=bool)
    for h, ray in enumerate(per_heading):
        for r, (cells, dists) in enumerate(ray):
            offsets[h, r, : len(cells)] = cells
            dist[h, r, : len(cells)] = dists
            valid[h, r, : len(cells)] = True
    return offsets, dist, valid
