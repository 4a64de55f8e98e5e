"""The ISPH engine on the seed's tank: hydrostatics, loads, free surface and probes in still water, and
the numerics (CG paths and preconditioners, shifting, wall rows, lattice, kernel and scheme).

Coarse versions of the validation cases (validation/hydrostatic.py and
validation/still_water.py run the full ones); test_engine_sloshing.py checks
free sloshing, test_engine_step.py the stepping.
"""

import numpy as np
import pytest

from warp_isph import ModelBuilder, SolverConfig, SolverISPH, Tank
from warp_isph.errors import CaseError
from warp_isph.probes import ProbeSet, WaveProbe
from warp_isph.runner import Simulation

G = 9.81
RHO = 1000.0


def run_still_water(dim, dx, H=0.05, size=None, t_end=0.6, nu=2e-4):
    size = size or ((0.1, 0.065) if dim == 2 else (0.06, 0.03, 0.065))
    model = ModelBuilder(Tank(size=size), dx, viscosity=nu).fill(H).finalize("cpu")
    solver = SolverISPH(model, SolverConfig())
    s0, s1, ctl = model.state(), model.state(), model.control()
    t, fz = 0.0, []
    while t < t_end:
        dt = solver.stable_dt(s0, ctl)
        solver.step(s0, s1, ctl, dt)
        s0, s1 = s1, s0
        t += dt
        if t > 0.5 * t_end:
            fz.append(solver.loads().force[2])
    return model, solver, s0, np.array(fz)


@pytest.fixture(scope="module")
def still_2d():
    return run_still_water(2, 0.0025)


def test_hydrostatic_pressure_against_depth(still_2d):
    model, solver, state, _ = still_2d
    nf = model.n_fluid
    x = state.particle_x.numpy()[:nf]
    p = state.particle_p.numpy()[:nf]
    depth = model.still_water_level - x[:, 2]
    # particles deeper than a quarter of the depth and away from the side walls by 2h
    sel = (depth > 0.25 * model.still_water_level) & (np.abs(x[:, 0]) < 0.05 - 2 * model.h)
    rel = p[sel] / (RHO * G * depth[sel]) - 1.0
    # 2 %: the bound asked of the gradient; the lattice's gradient factor (1.05 % in 2D at h = 1.3 dx) is inside it
    assert np.max(np.abs(np.mean(rel))) < 0.02
    assert np.percentile(np.abs(rel), 90) < 0.03


def test_hydrostatic_vertical_force_is_minus_weight(still_2d):
    model, _, _, fz = still_2d
    weight = model.liquid_mass * G
    # time average over the settled half of the run: within 1 % of the weight
    assert abs(np.mean(fz) / -weight - 1.0) < 0.01


@pytest.mark.slow
def test_still_water_settles_below_one_percent_of_the_wave_speed():
    """Still water at 5 mm (10 particles over 0.05 m) settles: from 3 s to 4 s the fastest
    particle stays below 1 % of sqrt(g d) (spurious velocities are load noise in every coupled
    run). Measured: 0.3-0.7 %; with the density term at 5 % (the previous default) 3.4-5.2 %,
    neither growing nor decaying (validation/still_water.py runs 30 s at 5 and 2.5 mm)."""
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.005, viscosity=1e-4).fill(0.05).finalize("cpu")
    sim = Simulation.from_model(model, SolverConfig())
    peak = 0.0
    sim.advance(3.0)
    for k in range(31, 41):
        sim.advance(0.1 * k)
        peak = max(peak, float(np.max(np.linalg.norm(sim.state.particle_v.numpy()[:model.n_fluid], axis=1))))
    assert peak < 0.01 * np.sqrt(G * 0.05)


def test_no_particle_inside_a_wall_and_surface_flags_on_top(still_2d):
    model, solver, state, _ = still_2d
    nf = model.n_fluid
    x = state.particle_x.numpy()[:nf]
    half = 0.05
    assert np.all(np.abs(x[:, 0]) < half) and np.all(x[:, 2] > 0.0)
    flags = solver.free_surface_flags() != 0
    assert flags.any()
    # free-surface (Dirichlet) particles only in the top layers: within 3 spacings of the surface
    assert np.all(x[flags, 2] > model.still_water_level - 3.0 * model.spacing)


def test_wave_probes_read_still_water_level_after_steps(still_2d):
    """After 0.6 s of still water the wave probes read the still-water level (z = 0.05 m)
    within 0.1 spacing. The colour function counts each particle with its volume m/rho_ref;
    with the summation density m/rho_j (cut to ~0.7 rho_ref at the surface) it read about
    +0.3 spacing high, which showed up as a spurious 'volume change'."""
    model, solver, state, _ = still_2d
    probes = ProbeSet(solver, [WaveProbe(f"p{k}", (x,)) for k, x in enumerate((-0.03, 0.0, 0.03))])
    eta = np.array(list(probes.evaluate(state).values()))
    assert np.all(np.abs(eta) < 0.1 * model.spacing), eta


def test_wave_probes_near_a_wall_read_the_same_level(still_2d):
    """A probe line within 2h of an end wall (one spacing and half a smoothing length from it)
    reads the same still-water level as one in the middle, within 0.15 spacing: the colour
    function is divided by the part of the kernel support outside the wall. Measured here
    0.10-0.11 dx below the middle line (0.094-0.098 dx before the wall-contact rule of
    kernels/step.py; the middle line itself moves by 0.02 dx between the two); without the
    division the same lines read 0.31-0.39 dx low."""
    model, solver, state, _ = still_2d
    dx = model.spacing
    xs = (-0.05 + dx, -0.05 + 0.5 * model.h, 0.0, 0.05 - dx)
    probes = ProbeSet(solver, [WaveProbe(f"p{k}", (x,)) for k, x in enumerate(xs)])
    eta = np.array(list(probes.evaluate(state).values()))
    assert np.all(np.abs(eta - eta[2]) < 0.15 * dx), eta / dx


@pytest.mark.parametrize("dim", [2, 3])
def test_pressure_probe_is_exact_for_a_linear_field(dim):
    """The pressure probe fits a linear field to the particles within 2h: on a linear pressure
    field it reads the exact value (float32 round-off) in the liquid, on a wall surface and in
    a floor corner, where the support is cut; above the free surface (dry) it reads 0."""
    from warp_isph.probes import PressureProbe

    size = (0.1, 0.06) if dim == 2 else (0.06, 0.04, 0.06)
    dx = 0.004
    model = ModelBuilder(Tank(size=size), dx).fill(0.04).finalize("cpu")
    solver = SolverISPH(model, SolverConfig())
    state = model.state()
    x = state.particle_x.numpy()
    a, g = 2000.0, np.array([300.0, -150.0 if dim == 3 else 0.0, -9810.0])
    state.particle_p.assign((a + x @ g).astype(np.float32))
    half = 0.5 * size[0]
    pts = {"inside": (0.011, 0.0, 0.017), "wall": (half, 0.0, 0.02), "corner": (-half, 0.0, 0.0),
           "dry": (0.0, 0.0, 0.04 + 0.6 * model.h)}
    probes = ProbeSet(solver, pressures=[PressureProbe(k, v) for k, v in pts.items()])
    got = probes.evaluate(state)
    for name in ("inside", "wall", "corner"):
        exact = a + np.dot(g, pts[name])
        assert got[name] == pytest.approx(exact, rel=2e-4, abs=0.5), name
    assert got["dry"] == 0.0


@pytest.mark.slow
def test_hydrostatic_3d_force():
    # 3D at 4 mm: 15 x 10 particles over the floor, 12 over the depth (at 6 across, the
    # bottom corners' fluid sinks into the corner: too coarse for a 3D corner)
    model, _, _, fz = run_still_water(3, 0.004, size=(0.06, 0.04, 0.065), t_end=0.3)
    assert abs(np.mean(fz) / -(model.liquid_mass * G) - 1.0) < 0.01


def test_cg_paths_agree():
    """The three CG code paths on the same steps: the native C++ CPU loop equals the
    Warp-language single launch bit for bit (same arithmetic in the same order), and the
    CUDA code path (one launch per pass, chunked reductions, capture_while) run on the CPU
    gives the same pressure to the tolerance."""
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.004).fill(0.05).finalize("cpu")
    results = []
    for path, chunks in (("native", 1), ("serial", 1), ("parallel", 7)):
        solver = SolverISPH(model, SolverConfig(reductions=chunks, ppe_preconditioner="jacobi"))
        solver.cg.path = path
        s0, s1, ctl = model.state(), model.state(), model.control()
        for _ in range(3):
            solver.step(s0, s1, ctl, 1e-3)
            s0, s1 = s1, s0
        results.append((s0.particle_p.numpy().astype(np.float64), solver.stats()))
    (pn, sn), (pa, sa), (pb, sb) = results
    assert np.array_equal(pn, pa) and sn["iterations_total"] == sa["iterations_total"]
    assert sa["failures"] == sb["failures"] == 0
    assert abs(sa["iterations_total"] - sb["iterations_total"]) <= 3
    # both stop at a relative residual of 1e-6; summation order differs -> agree to ~1e-5 relative
    assert np.linalg.norm(pa - pb) / np.linalg.norm(pa) < 1e-4


def test_particle_shifting_evens_out_a_disordered_cloud():
    """The default scheme's shifting on a disordered lattice under a uniform velocity: the
    shifts dr = -A h |u| dt grad C shrink as the cloud evens out (grad C -> 0), never exceed
    0.2 spacings, keep the particles in the tank, and leave a uniform velocity field exactly
    unchanged (the first-order carry-over u += (grad u) dr vanishes)."""
    import warp as wp

    dx = 0.005
    model = ModelBuilder(Tank(size=(0.1, 0.1)), dx).fill(0.1).finalize("cpu")
    solver = SolverISPH(model)
    assert solver.scheme.shifting > 0.0
    state = model.state()
    nf = model.n_fluid
    rng = np.random.default_rng(3)
    x = state.particle_x.numpy()
    x[:nf, [0, 2]] += rng.uniform(-0.2, 0.2, (nf, 2)) * dx
    state.particle_x.assign(x)
    v = np.zeros((model.n, 3), dtype=np.float32)
    v[:nf, 0] = 0.3
    state.particle_v.assign(v)
    solver._dt = 6e-3 / solver.scheme.shifting
    means = []
    for _ in range(12):
        solver.build_neighbours(state.particle_x)
        solver._shifting(state)
        dr = solver.shift_dr.numpy()[:nf]
        means.append(float(np.linalg.norm(dr, axis=1).mean()))
        assert np.linalg.norm(dr, axis=1).max() <= 0.2 * dx * (1 + 1e-5)
    assert np.array_equal(state.particle_v.numpy(), v)
    xn = state.particle_x.numpy()[:nf]
    assert np.all(np.abs(xn[:, 0]) < 0.05) and np.all((xn[:, 2] > 0.0) & (xn[:, 2] < 0.1))
    assert means[-1] < 0.6 * means[0]
    wp.synchronize()


def test_sgs_preconditioner_same_pressure_fewer_iterations():
    """numerics.ppe_preconditioner = "sgs" (CPU): the same steps give the same pressure as the
    Jacobi CG to the solve's tolerance, with at least 1.5x fewer CG iterations (measured 2.2x
    at 44k particles; symmetric Gauss-Seidel on a Poisson-type matrix). Its CG runs on the
    split system (Eisenstat's trick) and stops on the residual of the original system: the
    one it leaves in ``cg.r`` and reports is b - A x of the matrix it was given (to round-off)."""
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.002).fill(0.05).finalize("cpu")
    out = []
    for pre in ("jacobi", "sgs"):
        solver = SolverISPH(model, SolverConfig(ppe_preconditioner=pre, ppe_density_tolerance=0.0))
        s0, s1, ctl = model.state(), model.state(), model.control()
        for _ in range(3):
            solver.step(s0, s1, ctl, 1e-3)
            s0, s1 = s1, s0
        out.append((s0.particle_p.numpy().astype(np.float64), solver.stats()))
        if pre == "jacobi":
            continue
        solver.cg.solve(solver.ppe_matrix())      # the last PPE again, from the clamped pressure
        mat = solver.ppe_matrix()
        diag, offd, count, col = (a.numpy() for a in (mat.diag, mat.offd, mat.count, mat.col))
        x, b = solver.cg.x.numpy(), solver.cg.b.numpy()
        ax = diag * x + np.array([offd[i, :count[i]].astype(np.float64) @ x[col[i, :count[i]]]
                                  for i in range(len(x))])
        r = b - ax
        assert np.linalg.norm(solver.cg.r.numpy() - r) < 1e-6 * np.linalg.norm(r)     # measured 5e-8
        assert np.linalg.norm(r) / np.linalg.norm(b) == pytest.approx(solver.stats()["last_relative_residual"],
                                                                    rel=1e-5)
    (pj, sj), (ps, ss) = out
    assert sj["failures"] == ss["failures"] == 0
    assert np.linalg.norm(pj - ps) / np.linalg.norm(pj) < 1e-4
    assert ss["iterations_total"] * 1.5 <= sj["iterations_total"]


def test_neumann_wall_rows_hold_still_water_off_the_walls_at_its_density():
    """The default scheme's Neumann wall rows continue the liquid's hydrostatics into the walls
    (dp/dn = rho g.n): still water then stays off the walls without the wall-crossing
    safeguard (at most 5 % of the corrections the seed's wall rows need: measured 0 against
    hundreds), the vertical force equals the weight within 0.5 %, and the two liquid layers
    next to the floor keep their rest density within 0.5 % (measured 1.0001; 0.978 when the
    liquid rows counted gravity's push into the Neumann walls as a flux)."""
    out = {}
    for scheme in ("seed", "default"):
        model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.004, viscosity=2e-4, scheme=scheme).fill(0.05).finalize("cpu")
        solver = SolverISPH(model)
        s0, s1, ctl = model.state(), model.state(), model.control()
        t, fz = 0.0, []
        while t < 0.5:
            dt = solver.stable_dt(s0, ctl)
            solver.step(s0, s1, ctl, dt)
            s0, s1 = s1, s0
            t += dt
            if t > 0.25:
                fz.append(solver.loads().force[2])
        z = s0.particle_x.numpy()[: model.n_fluid, 2]
        floor = solver.ratio.numpy()[: model.n_fluid][z < 2.0 * model.spacing]
        out[scheme] = (float(np.mean(fz)) / (-model.liquid_mass * G), solver.stats()["wall_crossings"],
                       float(np.mean(floor)))
    assert abs(out["default"][0] - 1.0) < 0.005
    assert out["default"][1] <= 0.05 * out["seed"][1] and out["seed"][1] > 50
    assert abs(out["default"][2] - 1.0) < 0.005


def test_spacing_round_off_neither_drops_a_column_nor_warns(caplog):
    """A spacing given to a few digits (0.46 m / 12 = 0.0383333... m as 0.0383333 or
    0.0383334) makes the same 12-column lattice without the 'not a whole number' warning;
    a spacing that truly does not fit (0.039 m: 11.8 spacings) keeps 11 columns and warns."""
    import logging

    from warp_isph.builder import whole_cells

    assert whole_cells(0.46, 0.0383333) == whole_cells(0.46, 0.0383334) == 12
    assert whole_cells(0.46, 0.039) == 11
    for dx, warns in ((0.0383334, False), (0.039, True)):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="warp_isph.builder"):
            model = ModelBuilder(Tank(size=(0.46, 0.3)), dx).fill(0.1).finalize("cpu")
        x = model.initial_x[: model.n_fluid, 0]
        assert len(np.unique(np.round(x / dx, 3))) == whole_cells(0.46, dx)
        assert any("not a whole number" in r.getMessage() for r in caplog.records) == warns


def test_solver_takes_the_kernel_and_scheme_from_the_model():
    """The kernel and h belong to the model (its rest densities and wall layers are built with
    them): a solver on a seed-scheme model runs the cubic spline at h = 1.7 dx, and asking it
    for another scheme than the model's is refused with a message, not run."""
    seed = ModelBuilder(Tank(size=(0.1, 0.065)), 0.005, scheme="seed").fill(0.05).finalize("cpu")
    assert (seed.kernel, round(seed.h / seed.spacing, 9), seed.wall_layers) == ("cubic", 1.7, 3)
    assert SolverISPH(seed).scheme.name == "seed"
    with pytest.raises(CaseError, match="built for scheme 'seed'"):
        SolverISPH(seed, SolverConfig(scheme="default"))
    model = ModelBuilder(Tank(size=(0.1, 0.065)), 0.005).fill(0.05).finalize("cpu")
    assert (model.kernel, round(model.h / model.spacing, 9), model.wall_layers) == ("wendland", 2.0, 4)
