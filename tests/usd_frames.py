"""Synthetic runs for the USD tests: run information, random frames (the tank optionally moving), a writer
run over them, and the fluid's values read back from a stage."""

from __future__ import annotations

import math

import numpy as np
from pxr import UsdGeom

from warp_isph.adapters.usd import FLUID_PRIM, UsdWriter
from warp_isph.output_frames import Frame, RunInfo

INTERVAL = 0.01


def make_info(n=120, frames=12, dim=2):
    rng = np.random.default_rng(7)
    walls = np.zeros((40, 3))
    walls[:, 0] = rng.uniform(-0.06, 0.06, 40)
    walls[:, 2] = rng.uniform(-0.004, 0.0, 40)
    if dim == 3:
        walls[:, 1] = rng.uniform(-0.03, 0.03, 40)
    return RunInfo(case_name="synthetic", dim=dim, plane="xz" if dim == 2 else "xyz", spacing=0.002, n_fluid=n,
                   n_wall=40, tank_size=(0.1, 0.065) if dim == 2 else (0.1, 0.05, 0.065),
                   reference_point=(0.0, 0.0, 0.01), output_interval=INTERVAL, wall_positions=walls,
                   end_time=INTERVAL * (frames - 1), extra={"note": "test", "gravity": 9.81})


def make_frames(n=120, frames=12, dim=2, move_from=None, seed=3):
    """Distinct random frames; the tank rolls and heaves from frame ``move_from`` on."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(frames):
        x = rng.uniform([-0.05, -0.025, 0.0], [0.05, 0.025, 0.05], (n, 3))
        v = rng.normal(0.0, 0.1, (n, 3))
        if dim == 2:
            x[:, 1] = 0.0
            v[:, 1] = 0.0
        ang = 0.0 if move_from is None or k < move_from else 0.05 * math.sin(3.0 * k)
        c, s = math.cos(ang), math.sin(ang)
        R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        origin = np.zeros(3) if move_from is None or k < move_from else np.array([0.01 * k, 0.0, 0.002 * k])
        out.append(Frame(index=k, time=k * INTERVAL, positions=x, velocities=v,
                         pressure=rng.uniform(0.0, 500.0, n), density=rng.uniform(990.0, 1010.0, n),
                         free_surface=(rng.random(n) > 0.8).astype(np.int32),
                         force=rng.normal(0.0, 10.0, 3) + [0.0, 0.0, -50.0], moment=rng.normal(0.0, 1.0, 3),
                         rotation=R, origin=origin))
    return out


def write(path, frames, info=None, **kw):
    info = info or make_info(n=len(frames[0].pressure), frames=len(frames))
    w = UsdWriter(path, **kw)
    w.open(info)
    try:
        for f in frames:
            w.write(f)
    finally:
        w.close()
    return w


def read_fluid(stage, tc):
    pts = UsdGeom.Points(stage.GetPrimAtPath(FLUID_PRIM))
    pv = UsdGeom.PrimvarsAPI(pts.GetPrim())
    return {"points": np.asarray(pts.GetPointsAttr().Get(tc)),
            "velocities": np.asarray(pts.GetVelocitiesAttr().Get(tc)),
            "pressure": np.asarray(pv.GetPrimvar("pressure").Get(tc)),
            "density": np.asarray(pv.GetPrimvar("density").Get(tc)),
            "freeSurface": np.asarray(pv.GetPrimvar("freeSurface").Get(tc)),
            "ids": np.asarray(pts.GetIdsAttr().Get(tc)),
            "extent": np.asarray(pts.GetExtentAttr().Get(tc))}
