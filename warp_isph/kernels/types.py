"""Warp structs shared by the kernels."""

import warp as wp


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
