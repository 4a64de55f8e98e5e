"""The tank's inside surfaces as quads (the stage's translucent shell, ``/World/Tank/Walls/Surface``)."""

from __future__ import annotations

import numpy as np


def tank_surface(info, closed: bool) -> tuple[np.ndarray, list[int], list[int]]:
    """Quads of the tank's inside surfaces (tank frame), normals pointing into the tank."""
    size = [float(s) for s in info.tank_size]
    H = size[-1]
    if info.dim == 3:
        hx, hy = 0.5 * size[0], 0.5 * size[1]
    else:
        half_t = float(info.spacing)           # a 2D tank as a slab one spacing either side
        if info.plane == "yz":
            hx, hy = half_t, 0.5 * size[0]
        else:
            hx, hy = 0.5 * size[0], half_t
    corners = {  # (centre, inward normal)
        "floor": ((0.0, 0.0, 0.0), (0, 0, 1)),
        "x-": ((-hx, 0.0, 0.5 * H), (1, 0, 0)),
        "x+": ((hx, 0.0, 0.5 * H), (-1, 0, 0)),
        "y-": ((0.0, -hy, 0.5 * H), (0, 1, 0)),
        "y+": ((0.0, hy, 0.5 * H), (0, -1, 0)),
        "roof": ((0.0, 0.0, H), (0, 0, -1)),
    }
    faces = ["floor"]
    if info.dim == 3:
        faces += ["x-", "x+", "y-", "y+"]
    elif info.plane == "yz":
        faces += ["y-", "y+"]
    else:
        faces += ["x-", "x+"]
    if closed:
        faces.append("roof")
    half = np.array([hx, hy, 0.5 * H])
    pts = []
    for name in faces:
        c, nrm = corners[name]
        c, nrm = np.array(c), np.array(nrm, dtype=float)
        ax = int(np.argmax(np.abs(nrm)))
        u, v = [a for a in range(3) if a != ax]
        quad = []
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = c.copy()
            p[u] += su * half[u]
            p[v] += sv * half[v]
            quad.append(p)
        if np.dot(np.cross(quad[1] - quad[0], quad[2] - quad[0]), nrm) < 0:
            quad = quad[::-1]
        pts.extend(quad)
    counts = [4] * len(faces)
    return np.array(pts), counts, list(range(4 * len(faces)))

