"""``rom.png``: the identified reduced-order tank against linear theory and against its SPH runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import save_figure, subplots


def plot_rom(data: dict, out_dir: Path) -> Path:
    """Three panels: modal frequencies, masses and heights (identified and linear theory); the force
    ratio |F| / (m_l sigma^2 A) of the forced runs, the ROM and linear theory; the horizontal force
    of one forced run, SPH and the ROM replayed on its motion. Returns the figure's path."""
    from .rom import RomSpec
    from .rom_identify import _steady

    spec = RomSpec(**{k: data[k] for k in ("dof", "axis", "liquid_mass", "depth", "reference_point", "gravity",
                                           "rigid_mass", "rigid_height", "modes", "dim", "plane")})
    th = data["theory"]
    fig, axes = subplots(1, 3, figsize=(15, 4.3))
    ax = axes[0]
    n = np.arange(1, len(spec.modes) + 1)
    for key, marker, label in (("omega", "o", "omega_n [rad/s]"), ("mass", "s", "m_n / m_l x 10"),
                               ("height", "^", "h_n / h x 10")):
        scale = {"omega": 1.0, "mass": 10.0 / spec.liquid_mass, "height": 10.0 / spec.depth}[key]
        th_scale = {"omega": 1.0, "mass": 10.0 / th["liquid_mass"], "height": 10.0 / spec.depth}[key]
        ax.plot(n, [m[key] * scale for m in spec.modes], marker, ms=8, label=f"{label}, identified")
        ax.plot(n, [m[key] * th_scale for m in th["modes"]], "k" + marker, mfc="none", ms=11)
    ax.set_xticks(n)
    ax.set_xlabel("mode (open: linear theory)")
    ax.set_title("identified model")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[1]
    amp = data["identification"]["forced_amplitude_m"]
    name = "fx" if spec.axis == 0 else "fy"
    w1 = spec.modes[0]["omega"]
    rows = [r for r in data["identification"]["forced"] if f"{name}_amp" in r]
    sig = np.linspace(0.3 * w1, 2.0 * w1, 500)
    rom_f = [abs(_steady(spec, s, amp, spec.axis)[0]) / (spec.liquid_mass * s * s * amp) for s in sig]
    th_spec = RomSpec(spec.dof, spec.axis, th["liquid_mass"], spec.depth, spec.reference_point, spec.gravity,
                      th["rigid_mass"], th["rigid_height"], th["modes"], spec.dim, spec.plane)
    th_f = [abs(_steady(th_spec, s, amp, spec.axis)[0]) / (th["liquid_mass"] * s * s * amp) for s in sig]
    ax.semilogy(sig / w1, rom_f, "C0-", label="ROM")
    ax.semilogy(sig / w1, th_f, "k--", lw=1.0, label="linear theory")
    ax.semilogy([r["sigma_rad_s"] / w1 for r in rows],
                [r[f"{name}_amp"] / (spec.liquid_mass * r["sigma_rad_s"] ** 2 * amp) for r in rows], "C1o",
                label="SPH forced runs")
    ax.set_xlabel("sigma / omega_1 (identified)")
    ax.set_ylabel(f"|{name}| / (m_l sigma^2 A)")
    ax.set_title("force ratio")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    ax = axes[2]
    checks = data.get("check") or []
    if checks:
        c = min(checks, key=lambda c: abs(c["sigma_rad_s"] / w1 - 0.7))
        ax.plot(c["time"], c["sph"], "C1-", lw=1.0, label="SPH")
        ax.plot(c["time"], c["rom"], "C0--", lw=1.0, label="ROM")
        ax.set_title(f"{name} at sigma/omega_1 = {c['sigma_rad_s'] / w1:.2f}: RMS difference "
                     f"{100 * c['rms_difference_over_rms']:.1f} %")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{name} [N{'/m' if spec.dim == 2 else ''}]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return save_figure(fig, Path(out_dir) / "rom.png", dpi=110)

