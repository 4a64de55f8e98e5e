"""A 1-DOF ship-roll model as an FMI 2.0 co-simulation FMU (pythonfmu), standing in for a
real ship-motion model in the anti-roll tank example.

    (I + I_f) phi'' + B44 phi' + (C44 - k_f) phi = M_wave(t) + L_t K_tank

phi: roll [rad], SNAME (x forward, positive starboard down); I: roll inertia
of the ship without the tank liquid, added inertia included [kg m^2]; B44:
linear roll damping [N m s/rad]; C44: restoring of the ship without the
liquid [N m/rad]; M_wave = A s(t) sin(2 pi t / T_wave) with a C2 ramp s over
``wave_ramp`` seconds [N m]; K_tank: roll moment of the tank liquid on the
ship about the roll axis, per metre of tank length [N m/m] (input, from the
tank FMU's ``mx``), times the tank length L_t [m].

``liquid_frozen = true`` replaces the tank input by the liquid frozen solid:
I_f = ``frozen_inertia`` (its roll inertia about the roll axis) and k_f =
``frozen_heeling`` (m g z_G, the heeling moment of its weight per radian);
both are 0 and unused when the liquid is free, because the tank FMU's moment
already holds its weight and inertia.

Outputs: roll, pitch, yaw (0) and their first and second time derivatives,
the SNAME angular motion the tank FMU takes as input; ``wave_moment``.
Inside a communication step the equation is integrated with RK4 sub-steps of
at most ``max_substep`` seconds, the tank moment held (zero-order hold);
``roll_acc`` at the end of the step is evaluated with that held moment, so
the outputs have no direct feed-through.
"""

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

from warp_isph.adapters.fmi import pin_globals

pin_globals(globals())   # pythonfmu 0.7.0 loader workaround (see warp_isph.adapters.fmi.pin_globals)


def _ramp(u: float) -> float:
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


class ShipRoll(Fmi2Slave):
    """1-DOF linear ship roll in regular beam-sea roll moment, coupled to a tank moment."""

    author = "warp_isph example"
    description = "1-DOF ship roll (inertia, damping, restoring, wave moment) with an anti-roll tank moment input"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.inertia = 6.229
        self.damping = 3.499
        self.restoring = 200.0
        self.wave_amplitude = 1.502
        self.wave_period = 1.171
        self.wave_ramp = 3.0
        self.tank_length = 0.5
        self.liquid_frozen = False
        self.frozen_inertia = 0.0
        self.frozen_heeling = 0.0
        self.max_substep = 1.0e-3
        self.tank_K = 0.0
        self.tank_M = 0.0
        self.tank_N = 0.0
        self.roll = self.roll_vel = self.roll_acc = 0.0
        self.pitch = self.pitch_vel = self.pitch_acc = 0.0
        self.yaw = self.yaw_vel = self.yaw_acc = 0.0
        self.wave_moment = 0.0
        par, fixed = Fmi2Causality.parameter, Fmi2Variability.fixed
        docs = {
            "inertia": "roll inertia without the tank liquid, added inertia included [kg m2]",
            "damping": "linear roll damping [N m s/rad]",
            "restoring": "roll restoring without the tank liquid [N m/rad]",
            "wave_amplitude": "amplitude of the wave roll moment [N m]",
            "wave_period": "period of the wave roll moment [s]",
            "wave_ramp": "ramp-up time of the wave moment [s]",
            "tank_length": "length of the tank along the ship (tank moment is per metre) [m]",
            "frozen_inertia": "roll inertia of the frozen liquid about the roll axis [kg m2]",
            "frozen_heeling": "heeling moment per radian of the frozen liquid's weight [N m/rad]",
            "max_substep": "largest RK4 sub-step [s]",
        }
        for name, doc in docs.items():
            self.register_variable(Real(name, causality=par, variability=fixed, description=doc))
        self.register_variable(Boolean("liquid_frozen", causality=par, variability=fixed,
                                       description="true: the tank liquid frozen solid (tank input unused)"))
        for name in ("tank_K", "tank_M", "tank_N"):
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description="moment of the tank liquid on the ship about the roll axis, "
                                                    "SNAME axes, per metre of tank length [N m/m]"))
        for name in ("roll", "pitch", "yaw", "roll_vel", "pitch_vel", "yaw_vel",
                     "roll_acc", "pitch_acc", "yaw_acc", "wave_moment"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        description=f"{name} (SNAME; rad, rad/s, rad/s2, N m)"))

    def _moment(self, t: float) -> float:
        ramp = _ramp(t / self.wave_ramp) if self.wave_ramp > 0.0 else 1.0
        return self.wave_amplitude * ramp * math.sin(2.0 * math.pi * t / self.wave_period)

    def _acc(self, t: float, phi: float, dphi: float, k_tank: float) -> float:
        if self.liquid_frozen:
            inertia = self.inertia + self.frozen_inertia
            restoring = self.restoring - self.frozen_heeling
            external = self._moment(t)
        else:
            inertia, restoring = self.inertia, self.restoring
            external = self._moment(t) + self.tank_length * k_tank
        return (external - self.damping * dphi - restoring * phi) / inertia

    def exit_initialization_mode(self):
        self.roll_acc = self._acc(0.0, self.roll, self.roll_vel, self.tank_K)
        self.wave_moment = self._moment(0.0)

    def do_step(self, current_time, step_size):
        if not (step_size > 0.0 and self.inertia > 0.0 and self.max_substep > 0.0
                and math.isfinite(self.tank_K)):
            self.log(f"ShipRoll: refused step at t = {current_time}: step size {step_size}, inertia "
                     f"{self.inertia}, tank_K {self.tank_K}")
            return False
        n = max(1, math.ceil(step_size / self.max_substep - 1e-9))
        dt = step_size / n
        t, phi, dphi, k = current_time, self.roll, self.roll_vel, self.tank_K
        for _ in range(n):
            a1 = self._acc(t, phi, dphi, k)
            p2, v2 = phi + 0.5 * dt * dphi, dphi + 0.5 * dt * a1
            a2 = self._acc(t + 0.5 * dt, p2, v2, k)
            p3, v3 = phi + 0.5 * dt * v2, dphi + 0.5 * dt * a2
            a3 = self._acc(t + 0.5 * dt, p3, v3, k)
            p4, v4 = phi + dt * v3, dphi + dt * a3
            a4 = self._acc(t + dt, p4, v4, k)
            phi += dt / 6.0 * (dphi + 2.0 * v2 + 2.0 * v3 + v4)
            dphi += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            t += dt
        t_end = current_time + step_size
        self.roll, self.roll_vel = phi, dphi
        self.roll_acc = self._acc(t_end, phi, dphi, k)
        self.wave_moment = self._moment(t_end)
        return True
