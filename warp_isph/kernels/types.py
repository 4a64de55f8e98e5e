"""Warp structs shared by the kernels."""

import warp as wp

# A wall particle is in contact with the liquid when a fluid particle lies within
# WALL_CONTACT_Q * h of it (three quarters of the 2h support). At the support's rim the
# Laplacian weight goes to zero: a wall cluster held only by such a coupling makes a PPE
# block that is singular to round-off, and its density source then drives the CG solve
# to ~1e10 Pa (SPHERIC-10 at 6.95 s: one fluid particle at 1.999 h from a wall).
WALL_CONTACT_Q = wp.constant(1.5)

# The row type of a particle in the step's PPE (the solver's ``dirichlet`` array):
ROW_UNKNOWN = wp.constant(0)        # a row of the PPE: its pressure is solved for
ROW_SURFACE = wp.constant(1)        # free-surface fluid or a dry wall particle: p given (Dirichlet)
ROW_NEAR_SURFACE = wp.constant(2)   # the fluid layer under the surface: p given (Dirichlet)
ROW_OUT = wp.constant(4)            # a wall particle without liquid contact: in no row, p = 0


@wp.struct
class SphConstants:
    """The constants of a model's pair sums (SI): particle ``mass`` [kg; 2D: kg/m], the rest
    density ``rho_ref`` [kg/m^3], ``inv_h`` = 1 / smoothing length [1/m], the kernel's
    normalisation ``alpha`` and id ``kind`` (:mod:`warp_isph.kernels.sph`), and ``eta2`` =
    (0.1 h)^2 [m^2], the Laplacian's regularisation."""

    mass: float
    rho_ref: float
    inv_h: float
    alpha: float
    kind: int
    eta2: float


def struct_of(cls, **values):
    """An instance of the Warp struct ``cls`` with these field values (host side; fields not named
    keep Warp's defaults: zeros, empty arrays). AttributeError for a name that is not a field."""
    out = cls()
    for name, value in values.items():
        if name not in cls.vars:
            raise AttributeError(f"{cls.key} has no field {name!r}")
        setattr(out, name, value)
    return out


def sph_constants(mass: float, rho_ref: float, inv_h: float, alpha: float, kind: int,
                  eta2: float = 0.0) -> SphConstants:
    """A :class:`SphConstants` with these values (host side)."""
    return struct_of(SphConstants, mass=mass, rho_ref=rho_ref, inv_h=inv_h, alpha=alpha, kind=int(kind), eta2=eta2)


@wp.struct
class Fields:
    """The per-particle fields of one time level, (n,) each, tank frame: positions ``x`` [m],
    velocities ``v`` [m/s], densities ``rho`` [kg/m^3] (a state's, or the predicted x*, u*, rho*)."""

    x: wp.array(dtype=wp.vec3)
    v: wp.array(dtype=wp.vec3)
    rho: wp.array(dtype=float)


def fields(x: wp.array, v: wp.array, rho: wp.array) -> Fields:
    """A :class:`Fields` over these arrays (host side)."""
    return struct_of(Fields, x=x, v=v, rho=rho)


@wp.struct
class TankBox:
    """The liquid's box in the tank frame [m], from ``lo`` to ``hi``; ``axes`` 1 where the box bounds
    that axis (0 along a 2D section's normal)."""

    lo: wp.vec3
    hi: wp.vec3
    axes: wp.vec3


@wp.struct
class Pairs:
    """What every pair pass reads besides the fields: the neighbour lists (``count`` (n,),
    ``index`` (n, width) int32, built at the start-of-step positions with a skin), the
    number of fluid particles ``n_fluid`` (particles from it on are walls) and the pair
    sums' constants ``sph``."""

    count: wp.array(dtype=wp.int32)
    index: wp.array2d(dtype=wp.int32)
    n_fluid: int
    sph: SphConstants


def pairs(count: wp.array, index: wp.array, n_fluid: int, sph: SphConstants) -> Pairs:
    """A :class:`Pairs` over these neighbour lists (host side)."""
    return struct_of(Pairs, count=count, index=index, n_fluid=int(n_fluid), sph=sph)


@wp.struct
class PPEMatrix:
    """The step's pressure Poisson matrix in compact fixed-width rows: row i is ``diag[i]``
    (n,) float64 on the diagonal and ``offd[i, k]`` (n, width) float32 at column
    ``col[i, k]`` (n, width) int32 for k < ``count[i]`` ((n,) int32): only the couplings
    to unknowns, so a product touches no padding (:func:`warp_isph.kernels.ppe.assemble_ppe`)."""

    diag: wp.array(dtype=wp.float64)
    offd: wp.array2d(dtype=wp.float32)
    count: wp.array(dtype=wp.int32)
    col: wp.array2d(dtype=wp.int32)


def ppe_matrix(diag: wp.array, offd: wp.array, count: wp.array, col: wp.array) -> PPEMatrix:
    """A :class:`PPEMatrix` over these arrays (host side)."""
    return struct_of(PPEMatrix, diag=diag, offd=offd, count=count, col=col)


@wp.struct
class FrameMotion:
    """Motion of the tank frame relative to the earth, expressed in the tank frame (SI).

    gravity:   gravitational acceleration [m/s^2] in tank axes
    accel:     linear acceleration of the tank-frame origin [m/s^2]
    omega:     angular velocity of the tank frame [rad/s]
    omega_dot: angular acceleration of the tank frame [rad/s^2]
    """

    gravity: wp.vec3
    accel: wp.vec3
    omega: wp.vec3
    omega_dot: wp.vec3


@wp.func
def body_force(fm: FrameMotion, x: wp.vec3, v: wp.vec3) -> wp.vec3:
    """Acceleration of a fluid particle from gravity and the frame's inertia.

    In the (non-inertial) tank frame, with r and u the particle's position and
    velocity in that frame:
        f = g - a_O - omega_dot x r - omega x (omega x r) - 2 omega x u
    (gravity, translation of the origin, Euler, centrifugal, Coriolis).
    """
    w = fm.omega
    return (fm.gravity - fm.accel - wp.cross(fm.omega_dot, x)
            - wp.cross(w, wp.cross(w, x)) - 2.0 * wp.cross(w, v))
