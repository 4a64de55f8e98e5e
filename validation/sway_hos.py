"""The swayed tank in nonlinear potential flow: a high-order spectral (HOS) reference for
``validation/sway_sloshing.py``, which holds what linear theory leaves out (the even modes a
swayed tank gets at second order and the odd modes' own nonlinearity).

Potential flow in the tank frame, x from the left wall (0 <= x <= L), z up from the still
level, depth h: the walls are no-flux, so the potential and the elevation are cosine series in
k_n = n pi / L; the tank's acceleration X''(t) enters as the body force's potential X'' (x - L/2)
on the free surface. Zakharov's form of the free-surface conditions, for the elevation eta(x, t)
and the surface potential phi_s(x, t) = phi(x, eta, t):

    eta_t   = -eta_x phi_s,x + (1 + eta_x^2) W,
    phi_s,t = -g eta - X'' (x - L/2) - phi_s,x^2 / 2 + (1 + eta_x^2) W^2 / 2,

W the vertical velocity at the surface, from the HOS expansion of order M (West, Brueckner,
Janda, Milder & Milton 1987; Dommermuth & Yue 1987) about z = 0: phi = sum_m phi^(m),
phi^(1)(x, 0) = phi_s, phi^(m)(x, 0) = -sum_{l=1}^{m-1} eta^l / l! d_z^l phi^(m-l)(x, 0), and
W = sum_m sum_{l=0}^{M-m} eta^l / l! d_z^(l+1) phi^(m)(x, 0); in finite depth the mode
cos(k x) cosh(k (z + h)) / cosh(k h) has d_z^l = k^l (tanh(k h) for odd l) at z = 0. Collocation
on N cell-centred points, dense N x N operators (N = 128: 64 odd and 64 even modes), classical
Runge-Kutta, and after each step the smoothing filter exp(-36 (n / N)^36) on both fields
(Hou & Li 2007) against the aliasing of the products. The start is the liquid at rest with the
tank at rest, under the motion's own acceleration (``motion.sample(t).acc[1]``, the sway axis),
as in :func:`sway_theory.linear_response`.

Checks (``python validation/sway_hos.py``, 8 s at the case's left probe, 28.5 mm from the
wall): with the forcing scaled down 1000x and the result scaled back, the HOS reproduces the
linear modal response of 200 modes to 0.34 % RMS (the linear limit, its signs and the start);
at A = 5 mm order M = 2 differs from M = 3 by 0.39 %, N = 256 from N = 128 by 0.21 %, dt =
0.5 ms from 1 ms by 0.20 %, and the nonlinear elevation from the linear one by 9.9 %.
"""

from __future__ import annotations

import math

import numpy as np

from sway_theory import DEPTH, G, L

ORDER, POINTS, DT = 3, 128, 1.0e-3


class HOSTank:
    """The operators of the spectral method on ``n`` points for a tank ``length`` x ``depth`` [m]."""

    def __init__(self, length: float = L, depth: float = DEPTH, n: int = POINTS, order: int = ORDER, g: float = G):
        self.length, self.depth, self.n, self.order, self.g = length, depth, n, order, g
        self.x = (np.arange(n) + 0.5) * length / n
        k = np.arange(n) * math.pi / length
        self.k = k
        c = np.cos(np.outer(self.x, k))                       # grid <- coefficients
        w = np.full(n, 2.0 / n)
        w[0] = 1.0 / n
        self.cinv = cinv = w[:, None] * c.T                   # coefficients <- grid (exact for n modes)
        self.ddx = (-np.sin(np.outer(self.x, k)) * k[None, :]) @ cinv
        th = np.tanh(k * depth)
        self.dz = [None] + [c @ ((k**l * (th if l % 2 else 1.0))[:, None] * cinv) for l in range(1, order + 1)]
        self.filter = c @ (np.exp(-36.0 * (np.arange(n) / n) ** 36)[:, None] * cinv)

    def sampler(self, points: np.ndarray) -> np.ndarray:
        """The matrix that evaluates the cosine series of grid values at ``points`` [m from the left
        wall] (spectral, not linear between the points)."""
        return np.cos(np.outer(points, self.k)) @ self.cinv

    def vertical_velocity(self, eta: np.ndarray, phis: np.ndarray) -> np.ndarray:
        """W = phi_z at the surface from the HOS expansion of order ``self.order``."""
        m_max = self.order
        powers = [np.ones_like(eta)]
        for l in range(1, m_max + 1):
            powers.append(powers[-1] * eta / l)                # eta^l / l!
        modes = [None, phis]
        for m in range(2, m_max + 1):
            modes.append(-sum(powers[l] * (self.dz[l] @ modes[m - l]) for l in range(1, m)))
        return sum(powers[l] * (self.dz[l + 1] @ modes[m]) for m in range(1, m_max + 1) for l in range(0, m_max - m + 1))

    def rhs(self, eta: np.ndarray, phis: np.ndarray, acc: float) -> tuple[np.ndarray, np.ndarray]:
        w = self.vertical_velocity(eta, phis)
        ex, px = self.ddx @ eta, self.ddx @ phis
        slope = 1.0 + ex * ex
        return (-ex * px + slope * w,
                -self.g * eta - acc * (self.x - 0.5 * self.length) - 0.5 * px * px + 0.5 * slope * w * w)


def hos_response(motion, t_end: float, probes_from_wall, *, order: int = ORDER, n: int = POINTS, dt: float = DT,
                 scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The elevation [m] at ``probes_from_wall`` [m from the left wall] every step ``dt`` [s] from
    rest to ``t_end`` under the motion's sway acceleration times ``scale`` (the result divided by
    ``scale`` again). Returns t (m,) and eta (m, probes)."""
    tank = HOSTank(n=n, order=order)
    steps = int(round(t_end / dt))
    t_half = np.arange(2 * steps + 1) * 0.5 * dt
    acc = scale * np.array([motion.sample(float(t)).acc[1] for t in t_half])
    probes = np.atleast_1d(np.asarray(probes_from_wall, dtype=float))
    at = tank.sampler(probes)
    eta, phis = np.zeros(n), np.zeros(n)
    out = np.zeros((steps + 1, len(probes)))
    for s in range(steps):
        a0, a1, a2 = acc[2 * s], acc[2 * s + 1], acc[2 * s + 2]
        k1 = tank.rhs(eta, phis, a0)
        k2 = tank.rhs(eta + 0.5 * dt * k1[0], phis + 0.5 * dt * k1[1], a1)
        k3 = tank.rhs(eta + 0.5 * dt * k2[0], phis + 0.5 * dt * k2[1], a1)
        k4 = tank.rhs(eta + dt * k3[0], phis + dt * k3[1], a2)
        eta = tank.filter @ (eta + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]))
        phis = tank.filter @ (phis + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]))
        if not np.all(np.isfinite(eta)):
            raise RuntimeError(f"the HOS reference blew up at t = {(s + 1) * dt:.3f} s")
        out[s + 1] = at @ eta
    return np.arange(steps + 1) * dt, out / scale


def against_record(motion, t_end: float, t: np.ndarray, left: np.ndarray, right: np.ndarray,
                   probe_from_wall: float, series: np.ndarray, checks: bool = False) -> dict:
    """A record of the two wall probes (``left`` at ``probe_from_wall`` from the left wall,
    ``right`` as far from the right wall; still-water offsets removed) against the HOS reference
    of the same motion, and the reference against the linear ``series`` at the left probe: the
    raw left probe's RMS difference relative to the reference's RMS (whole record and halves),
    the antisymmetric parts (left - right) / 2 and the symmetric parts (left + right) / 2.
    With ``checks``, the reference's own checks at the left probe too (:func:`self_check`, under
    ``reference_checks``). Returns (summary dict, the reference's left and right elevations on ``t``)."""
    th, eh = hos_response(motion, t_end, [probe_from_wall, L - probe_from_wall])
    hl, hr = np.interp(t, th, eh[:, 0]), np.interp(t, th, eh[:, 1])
    ok = np.isfinite(left) & np.isfinite(right) & (t > 0.0)
    rms = lambda v, m=ok: float(np.sqrt(np.mean(v[m] ** 2)))  # noqa: E731
    half = t <= 0.5 * t_end
    anti_h, anti_s = 0.5 * (hl - hr), 0.5 * (left - right)
    sym_h, sym_s = 0.5 * (hl + hr), 0.5 * (left + right)
    res = {"reference": f"nonlinear potential flow, HOS order {ORDER}, {POINTS} points, dt {DT * 1e3:g} ms",
           "rms_diff_rel": rms(left - hl) / rms(hl),
           "first_half_rms_diff_rel": rms(left - hl, ok & half) / rms(hl, ok & half),
           "second_half_rms_diff_rel": rms(left - hl, ok & ~half) / rms(hl, ok & ~half),
           "antisymmetric_rms_diff_rel": rms(anti_s - anti_h) / rms(anti_h),
           "symmetric_rms_mm": 1000 * rms(sym_s), "reference_symmetric_rms_mm": 1000 * rms(sym_h),
           "symmetric_rms_diff_mm": 1000 * rms(sym_s - sym_h),
           "reference_vs_series_rms_rel": rms(hl - series) / rms(series),
           "reference_antisymmetric_vs_series_rms_rel": rms(anti_h - series) / rms(series)}
    if checks:
        res["reference_checks"] = self_check(motion, t_end, probe_from_wall, reference=eh[:, 0])
    return res, hl, hr


def self_check(motion, t_end: float, probe: float, reference: np.ndarray | None = None) -> dict:
    """The linear limit against the modal response, and the resolution checks at full amplitude
    (``reference``: the default resolution's elevation at ``probe``, each step, if already run)."""
    from sway_theory import linear_response

    rms = lambda v: float(np.sqrt(np.mean(v ** 2)))  # noqa: E731
    t, small = hos_response(motion, t_end, [probe], scale=1e-3)
    t_lin, eta_lin, _ = linear_response(motion, t_end, probe)
    lin = np.interp(t, t_lin, eta_lin)
    res = {"linear_limit_rms_rel": rms(small[:, 0] - lin) / rms(lin)}
    ref = hos_response(motion, t_end, [probe])[1] if reference is None else np.asarray(reference)[:, None]
    for name, kw in (("order_2", {"order": 2}), ("points_256", {"n": 256}), ("dt_0.5ms", {"dt": 0.5e-3})):
        tt, other = hos_response(motion, t_end, [probe], **kw)
        res[f"{name}_vs_reference_rms_rel"] = rms(np.interp(t, tt, other[:, 0]) - ref[:, 0]) / rms(ref[:, 0])
    res["nonlinear_vs_linear_rms_rel"] = rms(ref[:, 0] - lin) / rms(lin)
    return res


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from warp_isph.case import Case

    mot = Case.load("sway-sloshing").motion()
    for key, val in self_check(mot, 8.0, 0.0285).items():
        print(f"{key}: {val:.5f}")
