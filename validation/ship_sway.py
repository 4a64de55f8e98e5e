"""A ship as a mass on a sway spring, an FMI 2.0 co-simulation FMU (pythonfmu), for the tank-on-a-spring
check of ``validation/rom.py``: the same ship coupled in libcosimpy to the SPH tank FMU and to the
reduced-order tank FMU.

    (M + m_c) x'' = -k x + F_s,    F_s = F_tank + m_c a_held

x: sway [m]; M: the ship's mass without the tank liquid [kg, per metre of a 2D section]; k: the
spring [N/m per metre]; F_tank: the tank's sway force on the ship (input ``tank_fy``, the tank
FMU's ``fy`` with ``include_static = false``) [N/m]. The ship carries the mass m_c
(``carried_mass``, the liquid's) rigidly in its own inertia and takes back the tank's rigid-liquid
inertia -m_c a from the force, a_held being the acceleration the tank held over the step it
computed F_tank in (this ship's ``sway_acc`` one step earlier, in a fixed-step master that steps
all models from the same time): only the sloshing part of the tank's load is coupled explicitly,
so the coupling stays stable with a liquid as heavy as the ship. Inside a step the equation is
integrated with RK4 sub-steps of at most ``max_substep`` seconds, F_s held; ``sway_acc`` at the
end of the step comes from that held force (no direct feed-through). Starts at rest at
x = ``x0``.

Outputs ``sway``, ``sway_vel``, ``sway_acc`` (z-up tank axes: the tank FMU's inputs of the same names).
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

from warp_isph.adapters.fmi import pin_globals

pin_globals(globals())   # pythonfmu 0.7.0 loader workaround (see warp_isph.adapters.fmi.pin_globals)


class ShipSway(Fmi2Slave):
    """A mass on a sway spring carrying a tank liquid's rigid mass; input: the tank's sway force."""

    author = "warp_isph validation"
    description = "ship as a mass on a sway spring, coupled to a tank's sway force (its sloshing part)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.mass = 1.0
        self.carried_mass = 0.0
        self.stiffness = 1.0
        self.x0 = 0.0
        self.max_substep = 1.0e-3
        self.tank_fy = 0.0
        self.sway = self.sway_vel = self.sway_acc = 0.0
        self._acc_held = 0.0
        par, fixed = Fmi2Causality.parameter, Fmi2Variability.fixed
        for name, doc in (("mass", "ship mass without the tank liquid [kg/m]"),
                          ("carried_mass", "tank liquid mass carried rigidly by the ship [kg/m]"),
                          ("stiffness", "sway spring [N/m per metre]"), ("x0", "initial sway [m]"),
                          ("max_substep", "largest RK4 sub-step [s]")):
            self.register_variable(Real(name, causality=par, variability=fixed, description=doc))
        self.register_variable(Real("tank_fy", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="sway force of the tank on the ship [N/m]"))
        for name, doc in (("sway", "sway [m]"), ("sway_vel", "sway velocity [m/s]"),
                          ("sway_acc", "sway acceleration [m/s2]")):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        description=doc))

    def _acc(self, x: float, force: float) -> float:
        return (force - self.stiffness * x) / (self.mass + self.carried_mass)

    def exit_initialization_mode(self):
        self.sway, self.sway_vel = self.x0, 0.0
        self.sway_acc = self._acc(self.sway, 0.0)
        self._acc_held = 0.0                 # the tank's first load is that of the liquid at rest

    def do_step(self, current_time, step_size):
        if not (step_size > 0.0 and self.mass + self.carried_mass > 0.0 and math.isfinite(self.tank_fy)):
            self.log(f"ShipSway: refused step at t = {current_time}: step size {step_size}, tank_fy {self.tank_fy}")
            return False
        force = self.tank_fy + self.carried_mass * self._acc_held
        self._acc_held = self.sway_acc       # what the tank holds over this step
        n = max(1, math.ceil(step_size / self.max_substep - 1e-9))
        dt = step_size / n
        x, v = self.sway, self.sway_vel
        for _ in range(n):
            a1 = self._acc(x, force)
            a2 = self._acc(x + 0.5 * dt * v, force)
            a3 = self._acc(x + 0.5 * dt * (v + 0.5 * dt * a1), force)
            a4 = self._acc(x + dt * (v + 0.5 * dt * a2), force)
            x, v = x + dt * (v + dt / 6.0 * (a1 + a2 + a3)), v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        self.sway, self.sway_vel = x, v
        self.sway_acc = self._acc(x, force)
        return True
