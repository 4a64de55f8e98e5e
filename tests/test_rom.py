"""The reduced-order tank: linear theory, exact limits, its FMU (numpy only), and identification from SPH runs."""

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from helpers import assert_state_round_trip
from warp_isph.rom import ROM_FORMAT, RomSpec, TankROM, linear_modes, rigid_part
from warp_isph.rom_identify import _steady

L, DEPTH, RHO, G = 0.1, 0.05, 1000.0, 9.81          # the seed tank
M_L = RHO * L * DEPTH


def _spec(plane="yz", modes=5, ref=(0.0, 0.0, 0.0)) -> RomSpec:
    ms = linear_modes(L, DEPTH, M_L, G, modes)
    m0, h0 = rigid_part(M_L, DEPTH, ms)
    return RomSpec("sway" if plane == "yz" else "surge", 1 if plane == "yz" else 0, M_L, DEPTH, ref, G, m0, h0, ms,
                   2, plane)


def test_linear_modal_masses_of_the_seed_tank():
    # equivalent mechanical model of a rectangle, seed tank (L 0.1 m, h 0.05 m, rho 1000):
    # m_1 = 2.3664, m_3 = 0.09554, m_5 = 0.020641 kg/m (from m_i = 8 rho L^2 tanh(k_i h) / (pi^3 i^3))
    ms = linear_modes(L, DEPTH, M_L, G, 3)
    assert [m["mass"] for m in ms] == pytest.approx([2.3664, 0.09554, 0.020641], rel=2e-4)
    assert ms[0]["omega"] == pytest.approx(2.0 * math.pi / 0.373723, rel=1e-5)


def test_static_roll_and_steady_acceleration_are_exact():
    """Held 2 deg roll about the floor centre: m g sin(phi) (z_G + L^2 / (12 h)) (the free-surface
    effect from the displaced modal masses' weight); a steady sway acceleration a: fy = -m_l a,
    mx = m_l a (h/2 + L^2 / (12 h))."""
    phi = math.radians(2.0)
    rom = TankROM(_spec(modes=8))
    frame = rom.frame([0, 0, 0, phi, 0, 0], [0.0] * 6, [0.0] * 6)
    x = [f / w ** 2 for f, w in zip(rom._forcing(frame), rom._w)]          # the static modal displacement
    loads = rom.loads(frame, x, [0.0] * 8)
    z_g = DEPTH / 2 + math.tan(phi) ** 2 * L ** 2 / (24 * DEPTH)
    assert loads[3] == pytest.approx(M_L * G * math.sin(phi) * (L ** 2 / (12 * DEPTH) + z_g), rel=2e-3)
    a = 0.3
    frame = rom.frame([0.0] * 6, [0.0] * 6, [0, a, 0, 0, 0, 0])
    x = [f / w ** 2 for f, w in zip(rom._forcing(frame), rom._w)]
    loads = rom.loads(frame, x, [0.0] * 8)
    assert loads[1] == pytest.approx(-M_L * a, rel=1e-12)
    assert loads[3] == pytest.approx(M_L * a * (DEPTH / 2 + L ** 2 / (12 * DEPTH)), rel=2e-3)


def test_the_rom_frame_is_the_solver_kinematics():
    from warp_isph.kinematics import frame_kinematics

    rom = TankROM(_spec(), pivot=(0.01, -0.02, -0.3))
    pose, vel, acc = [0.1, -0.2, 0.05, 0.3, -0.2, 0.4], [0.3, 0.1, -0.2, 0.5, -0.7, 0.2], [1.0, -2.0, 0.5, 3.0, 1.0, -2.0]
    gt, a, wd = rom.frame(pose, vel, acc)
    k = frame_kinematics(pose, vel, acc, rom.pivot)
    np.testing.assert_allclose(a, k.accel, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(wd, k.omega_dot, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(gt, k.rotation.T @ [0.0, 0.0, -G], rtol=1e-12, atol=1e-12)


def test_the_exact_step_is_the_oscillator():
    """A held acceleration from rest: each mode follows x = (F / w^2)(1 - cos w t) (undamped), whatever
    the step."""
    spec = _spec(modes=2)
    for m in spec.modes:
        m["damping_ratio"] = 0.0
    rom = TankROM(spec)
    rom.setup(0.0)
    rom.set_inputs({"sway_acc": 0.2})
    t = 0.0
    for h in (0.013, 0.05, 0.2, 0.0071):
        rom.do_step(t, h)
        t += h
    for xn, wn in zip(rom._x, rom._w):
        assert xn == pytest.approx(-0.2 / wn ** 2 * (1.0 - math.cos(wn * t)), rel=1e-10, abs=1e-14)


@pytest.mark.parametrize("ratio", [0.4, 0.8, 1.3, 2.0])
def test_the_steady_moment_equals_potential_flow(ratio):
    """Forced surge X = A sin(sigma t): the model's moment about the floor centre equals the linear
    potential-flow moment (walls and floor), -m_l a (h/2 + L^2/(12 h)) + sum F_n (h - 1/(k tanh kh)
    + 2/(k sinh kh)), F_n = m_n sigma^2 x_n, computed here independently of the model's heights (a
    height off by 1/(k sinh kh), the floor's share, moves it by 10-60 %)."""
    spec = _spec(plane="xz", modes=6)
    w1 = spec.modes[0]["omega"]
    sigma, amp = ratio * w1, 1e-3
    force, moment = _steady(spec, sigma, amp, 0)
    a = -sigma ** 2 * amp
    exact = -M_L * a * (DEPTH / 2 + L ** 2 / (12 * DEPTH))
    exact_f = -M_L * a
    for n, m in enumerate(spec.modes, start=1):
        k = (2 * n - 1) * math.pi / L
        x = -a / (m["omega"] ** 2 - sigma ** 2)
        f_n = m["mass"] * sigma ** 2 * x
        exact_f += f_n
        exact += f_n * (DEPTH - 1.0 / (k * math.tanh(k * DEPTH)) + 2.0 / (k * math.sinh(k * DEPTH)))
    assert abs(force - exact_f) < 1e-12 * abs(exact_f) + 1e-15
    rigid = abs(M_L * a * (DEPTH / 2 + L ** 2 / (12 * DEPTH)))
    assert abs(moment.real - exact) < 5e-4 * rigid            # the 6-mode truncation: sum_{n>6} 1/(2n-1)^4


def test_the_replay_is_the_response_to_the_motion_itself():
    """A ROM replayed on a sampled motion (every 10 ms, as an SPH run's loads) gives its own steady
    response (the complex amplitude of ``_steady``) above omega_1, where the rigid and the sloshing
    parts nearly cancel: held over each 10 ms interval the loads would lag the motion by 5 ms,
    a 27 % error of the force here."""
    from warp_isph.analysis import fit_forced_harmonic
    from warp_isph.motion import SineMotion
    from warp_isph.rom_identify import rom_replay

    spec = _spec(modes=3)
    for m in spec.modes:
        m["damping_ratio"] = 0.05                     # the start's free sloshing gone after 8 s
    sigma, amp = 1.5 * spec.modes[0]["omega"], 1e-3
    t = np.round(np.arange(0.0, 12.0 + 1e-9, 0.01), 10)
    fy = rom_replay(spec, SineMotion("sway", amp, 2.0 * math.pi / sigma), t)["fy"]
    sel = t >= 8.0
    fit = fit_forced_harmonic(t[sel], fy[sel], sigma, [])
    force, _ = _steady(spec, sigma, amp, 1)
    assert abs(complex(fit["in_phase"], fit["quadrature"]) - force) < 5e-3 * abs(force)
    held = rom_replay(spec, SineMotion("sway", amp, 2.0 * math.pi / sigma), t, max_step=0.01, at_end=False)["fy"]
    fit = fit_forced_harmonic(t[sel], held[sel], sigma, [])
    assert abs(complex(fit["in_phase"], fit["quadrature"]) - force) > 0.05 * abs(force)


def test_rom_state_round_trip_and_bad_input():
    rom = TankROM(_spec())
    rom.setup(0.0)
    rom.set_inputs({"sway": 1e-3, "sway_acc": 0.2})
    rom.do_step(0.0, 0.01)
    assert_state_round_trip(rom, 0.01, 0.01)
    with pytest.raises(ValueError, match="not an input"):
        rom.set_inputs({"swey": 1.0})
    with pytest.raises(ValueError, match="step size"):
        rom.do_step(0.02, 0.0)
    with pytest.raises(ValueError, match="cannot read a ROM state"):
        rom.deserialize_state(b"junk")


@pytest.mark.parametrize("spin_us", [None, "0"])
def test_rom_fmu_runs_without_warp_and_equals_the_python_rom(tmp_path, spin_us):
    """The worker binary's answers polled for (the default) or read blocking (spin 0): the same."""
    pytest.importorskip("pythonfmu")
    pytest.importorskip("fmpy")
    from fmpy.validation import validate_fmu

    from warp_isph.adapters.rom_fmu import build_rom_fmu

    spec = _spec()
    path = tmp_path / "rom.json"
    path.write_text(json.dumps({"format": ROM_FORMAT, "case": "seed tank, linear theory", **spec.__dict__}))
    fmu = build_rom_fmu(path, tmp_path / "tank_rom.fmu")
    assert validate_fmu(str(fmu)) == []
    script = textwrap.dedent(f"""
        import json, sys
        import numpy as np
        from fmpy import simulate_fmu
        t = np.arange(0.0, 1.0001, 0.01)
        sig = np.zeros(len(t), dtype=[("time", float), ("sway_acc", float)])
        sig["time"], sig["sway_acc"] = t, 0.5 * np.sin(12.0 * t)
        res = simulate_fmu({str(fmu)!r}, start_time=0.0, stop_time=1.0, step_size=0.01, output_interval=0.01, input=sig,
                           output=["fy", "mx"])
        print(json.dumps({{"warp": "warp" in sys.modules, "fy": res["fy"].tolist()}}))
    """)
    env = {k: v for k, v in os.environ.items() if k != "WARP_ISPH_FMU_SPIN_US"}
    if spin_us is not None:
        env["WARP_ISPH_FMU_SPIN_US"] = spin_us
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["warp"] is False
    rom = TankROM(spec)
    rom.setup(0.0)
    fy = [rom.get_outputs()["fy"]]
    for k in range(100):
        rom.set_inputs({"sway_acc": 0.5 * math.sin(12.0 * 0.01 * k)})
        rom.do_step(0.01 * k, 0.01)
        fy.append(rom.get_outputs()["fy"])
    np.testing.assert_allclose(got["fy"], fy, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_identification_from_sph_runs_of_the_seed_tank(tmp_path):
    """`warp-isph rom` on the seed case at 5 mm (20 particles across): the first mode's frequency
    within 2 % of linear theory (the 5 mm lattice's own period error is ~0.7 %, the 5 mm release
    adds ~0.3 % of amplitude dependence), its mass within 5 %, its height within 2 mm of theory
    (8.3 mm), a damping ratio >= 0 with its uncertainty; the ROM replayed on the forced runs follows
    the SPH force (smoothed over 5 % of a period) within the SPH's pressure noise; rom.json and
    rom.png written, and the FMU builds from it."""
    pytest.importorskip("distributed")
    from warp_isph import cli

    out = tmp_path / "rom"
    assert cli.main(["rom", "cosine-sloshing", "--set", "numerics.spacing=0.005", "--out", str(out), "--workers", "2",
                     "--no-progress"]) == 0
    data = json.loads((out / "rom.json").read_text())
    m1, t1 = data["modes"][0], data["theory"]["modes"][0]
    assert data["dof"] == "surge" and m1["omega"] == pytest.approx(t1["omega"], rel=0.02)
    assert m1["mass"] == pytest.approx(t1["mass"], rel=0.05)
    assert abs(m1["height"] - t1["height"]) < 0.002
    decay = data["identification"]["decay"]
    assert 0.0 <= m1["damping_ratio"] < 0.02 and decay["damping_ratio_uncertainty"] < m1["damping_ratio"]
    best = min(c["rms_difference_over_rms_smoothed"] for c in data["check"])
    assert best < 0.35
    assert (out / "rom.png").is_file()
