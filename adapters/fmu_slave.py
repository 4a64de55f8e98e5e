"""The pythonfmu slave class of the tank FMU over :class:`warp_isph.adapters.fmi.TankCoSimulation`, and
the FMU script's helpers (:func:`pin_globals`), the variables' descriptions and the log forwarding;
what the tank, ROM and ship slaves share: their config, their parameters and motion inputs, a step."""

from __future__ import annotations

import copy
import functools
import json
import logging
import math
from pathlib import Path

from warp_isph.adapters.fmi import (CONFIG_NAME, INPUT_NAMES, TankCoSimulation, output_names, pack_state,
                                    unpack_state)
from warp_isph.errors import WarpISPHError
from warp_isph.motion import DOFS

log = logging.getLogger("warp_isph.adapters.fmi")


_SLAVE_SCRIPT = '''"""FMU entry point of a warp_isph tank (written by warp_isph.adapters.fmi.build_fmu).

The FMU runs in the Python interpreter of its host and imports warp_isph from
that interpreter's environment: install it there (pip install warp-isph[fmi]).
"""
try:
    from warp_isph.adapters.fmi import pin_globals, slave_base
except ImportError as exc:  # pragma: no cover - seen by hosts without warp_isph
    raise ImportError(
        "this FMU needs the Python package warp-isph in the Python that runs the host "
        "(pip install warp-isph[fmi]); " + str(exc)) from exc

pin_globals(globals())   # pythonfmu 0.7.0 loader workaround, see warp_isph.adapters.fmi.pin_globals
Fmi2Slave = slave_base()


class {model_name}(Fmi2Slave):
    """Incompressible SPH sloshing tank (warp_isph), FMI 2.0 co-simulation slave."""
'''


_PINNED_GLOBALS: list[dict] = []


def pin_globals(namespace: dict) -> None:
    """Keep a pythonfmu slave script's module globals alive (call it at the script's top level).

    pythonfmu 0.7.0's loader (``findClass`` in its binary) takes the slave
    module's ``__dict__`` with ``PyModule_GetDict`` -- a borrowed reference --
    and decrefs it after re-running the script in it, once per
    ``fmi2Instantiate``. Unchecked, the module's dict is freed after the first
    instance, and the next instantiation in the same process reads freed memory
    (seen as "module 'warp_isph.case' has no attribute 'WarpIsphTank'", or a
    crash). The loader runs the script's top level once per instantiation, so
    a script that calls this at its top level adds back the reference the
    loader drops.
    """
    _PINNED_GLOBALS.append(namespace)


@functools.cache
def slave_base() -> type:
    """The pythonfmu slave class of the tank FMU (made on first call; needs pythonfmu, ImportError without).

    The FMU's script defines ``class WarpIsphTank(Fmi2Slave)`` with this class
    bound to the name ``Fmi2Slave``: pythonfmu's loader looks for a class
    written exactly that way, and all the code stays in this module.
    """
    try:
        from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
        from pythonfmu.enums import Fmi2Status
    except ImportError as exc:
        raise ImportError(f"the FMI adapter needs pythonfmu (pip install warp-isph[fmi]): {exc}") from None

    class TankSlave(Fmi2Slave):
        """FMI 2.0 co-simulation slave over :class:`TankCoSimulation` (see the module docs)."""

        description = "Incompressible SPH sloshing tank: liquid loads for motion inputs (warp_isph)"
        author = "warp_isph"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            cfg = self._config = slave_config(self, CONFIG_NAME)
            self.case = cfg["case_parameter"]
            self.spacing = 0.0
            self.device = cfg.get("device", "cpu")
            self.axes = "z-up"
            self.include_static = True
            ref = cfg["reference_point"]
            self.pivot_x, self.pivot_y, self.pivot_z = (float(v) for v in ref)
            self._in = {n: 0.0 for n in INPUT_NAMES}
            self._out_names = output_names(cfg["wave_probes"], cfg["pressure_probes"])
            self._out = {n: 0.0 for n in self._out_names}
            self._cosim: TankCoSimulation | None = None
            self._error: str | None = None
            self._start_time = 0.0
            par, fixed = Fmi2Causality.parameter, Fmi2Variability.fixed
            self.register_variable(String("case", causality=par, variability=fixed,
                                          description="built-in case name or TOML path (default: the case "
                                                      "embedded at build time)"))
            self.register_variable(Real("spacing", causality=par, variability=fixed,
                                        description="particle spacing [m]; 0 = the case's"))
            self.register_variable(String("device", causality=par, variability=fixed,
                                          description="Warp device: cpu, cuda:0, ..."))
            register_frame_parameters(self, "tank frame", "true: total loads; false: minus the loads of the "
                                                          "liquid at rest in the upright tank")
            register_pivot(self, "z up, like the case file")
            register_motion_io(self, self._out_names)

        # -- logging ----------------------------------------------------------
        def _fail(self, msg: str, status=Fmi2Status.error) -> None:
            log.info("%s: %s", self.instance_name, msg)
            self.log(msg, status)

        def _forwarding(self):
            """Forward warnings of the warp_isph loggers during an FMI call to the host's FMI logger."""
            return _ForwardLogs(lambda msg: self.log(msg, Fmi2Status.warning))

        # -- FMI calls ----------------------------------------------------------
        def setup_experiment(self, start_time, stop_time=None, tolerance=None):
            self._start_time = float(start_time)

        def terminate(self):
            self._cosim = None          # free the particles (and device memory) now

        def exit_initialization_mode(self):
            with self._forwarding():
                self._exit_initialization_mode()

        def _exit_initialization_mode(self):
            self._cosim, self._error = None, None
            try:
                _quiet_warp()
                self._cosim = TankCoSimulation(
                    self._case_object(), spacing=float(self.spacing), device=self.device or None,
                    axes=self.axes, include_static=bool(self.include_static),
                    pivot=(self.pivot_x, self.pivot_y, self.pivot_z))
                self._check_outputs()
                self._cosim.setup(self._start_time)
                self._copy_outputs()
            except Exception as exc:  # noqa: BLE001 - an exception here would be fmi2Fatal for the host
                self._cosim = None
                self._error = f"bad parameters: {exc}"
                self._out = {n: math.nan for n in self._out_names}
                self._fail(self._error)

        def do_step(self, current_time, step_size):
            with self._forwarding():
                return self._do_step(current_time, step_size)

        def _do_step(self, current_time, step_size):
            if self._error is not None:
                self._fail(f"cannot step: {self._error}")
                return False
            if self._cosim is None:
                self._fail("cannot step: the FMU was not initialized (fmi2ExitInitializationMode)")
                return False
            try:
                self._cosim.set_inputs(self._in)
                self._cosim.do_step(current_time, step_size)
            except (ValueError, RuntimeError, WarpISPHError) as exc:
                self._fail(f"step t = {current_time:.9g} s, h = {step_size:.9g} s refused: {exc}", Fmi2Status.discard)
                return False
            except Exception as exc:  # noqa: BLE001 - never a Python exception into the host
                log.exception("step failed")
                self._fail(f"step t = {current_time:.9g} s failed: {type(exc).__name__}: {exc}")
                return False
            self._copy_outputs()
            return True

        # -- FMU state (fmi2GetFMUstate / SetFMUstate / (De)SerializeFMUstate) --
        def _get_fmu_state(self):
            return {"cosim": self._cosim.get_state() if self._cosim is not None else None,
                    "fmu": {"inputs": dict(self._in), "outputs": dict(self._out), "error": self._error,
                            "parameters": self._parameters()}}

        def _set_fmu_state(self, state):
            if self._parameters() != state["fmu"]["parameters"] and state["cosim"] is not None:
                self._fail("fmi2SetFMUstate: the state was taken with other parameters "
                           f"({state['fmu']['parameters']}); not restored")
                return
            self._in = dict(state["fmu"]["inputs"])
            self._out = dict(state["fmu"]["outputs"])
            self._error = state["fmu"]["error"]
            if state["cosim"] is not None and self._cosim is not None:
                try:
                    self._cosim.set_state(state["cosim"])
                except ValueError as exc:
                    self._fail(f"fmi2SetFMUstate: {exc}")

        @staticmethod
        def _fmu_state_to_bytes(state) -> bytes:
            return pack_state(state["cosim"], extra=state["fmu"])

        @staticmethod
        def _fmu_state_from_bytes(data: bytes):
            cosim, fmu = unpack_state(data)
            return {"cosim": cosim, "fmu": fmu}

        # -- helpers -----------------------------------------------------------
        def _parameters(self) -> dict:
            return {"case": self.case, "spacing": float(self.spacing), "device": self.device, "axes": self.axes,
                    "include_static": bool(self.include_static),
                    "pivot": [float(self.pivot_x), float(self.pivot_y), float(self.pivot_z)]}

        def _case_object(self):
            from warp_isph.case import Case

            cfg = self._config
            if self.case == cfg["case_parameter"]:
                return Case.from_dict(copy.deepcopy(cfg["case_data"]), f"{self.case} (embedded in the FMU)",
                                      Path(self.resources or "."))
            return Case.load(self.case)

        def _check_outputs(self) -> None:
            names = set(self._cosim.output_names)
            missing = [n for n in self._out_names if n not in names]
            extra = [n for n in self._cosim.output_names if n not in self._out]
            if missing or extra:
                self.log(f"case {self.case!r} has other probes than the FMU was built for: outputs "
                         f"{', '.join(missing) or '-'} stay NaN, probes {', '.join(extra) or '-'} are not "
                         "output (rebuild the FMU for this case)", Fmi2Status.warning)

        def _copy_outputs(self) -> None:
            out = self._cosim.get_outputs()
            self._out = {n: out.get(n, math.nan) for n in self._out_names}

    return TankSlave


_INPUT_DOC = {}
for _d in DOFS:
    _what = "angle" if _d in ("roll", "pitch", "yaw") else "translation"
    _INPUT_DOC[_d] = f"{_d} {_what} of the tank frame"
    _INPUT_DOC[f"{_d}_vel"] = f"time derivative of {_d}"
    _INPUT_DOC[f"{_d}_acc"] = f"second time derivative of {_d}"


def _output_doc(name: str) -> str:
    docs = {"fx": "force of the liquid on the tank, x", "fy": "force of the liquid on the tank, y",
            "fz": "force of the liquid on the tank, z", "mx": "moment of the liquid on the tank about the "
            "reference point, x", "my": "moment about the reference point, y", "mz": "moment about the "
            "reference point, z", "cog_x": "liquid centre of gravity, x (tank frame)",
            "cog_y": "liquid centre of gravity, y (tank frame)", "cog_z": "liquid centre of gravity, z (tank frame)"}
    if name in docs:
        return docs[name]
    if name.startswith("eta_"):
        return f"free-surface elevation above the still level at probe {name[4:]}"
    return f"pressure at probe {name[2:]}"


class _ForwardLogs(logging.Handler):
    """While active (a context manager), hands WARNING and worse records of the ``warp_isph``
    loggers to ``emit_message`` (the FMU's FMI logger)."""

    def __init__(self, emit_message):
        super().__init__(level=logging.WARNING)
        self._emit_message = emit_message
        self._logger = logging.getLogger("warp_isph")

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self._emit_message(f"{record.name}: {record.getMessage()}")
        except Exception:  # noqa: BLE001 - logging must never break a step
            pass

    def __enter__(self):
        self._logger.addHandler(self)
        return self

    def __exit__(self, *exc):
        self._logger.removeHandler(self)
        return False


def slave_config(slave, name: str) -> dict:
    """The JSON file ``name`` that the FMU's build put in the slave's resources folder; also sets
    the slave's ``version`` (which pythonfmu's ``__init__`` leaves empty) to warp_isph's."""
    from warp_isph import __version__

    config = json.loads((Path(slave.resources or ".") / name).read_text())
    slave.version = __version__
    return config


def register_frame_parameters(slave, frame: str, static: str) -> None:
    """Register a pythonfmu slave's fixed parameters ``axes`` (the outputs in z-up ``frame`` axes
    or SNAME axes) and ``include_static`` (described by ``static``)."""
    from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, String

    par, fixed = Fmi2Causality.parameter, Fmi2Variability.fixed
    slave.register_variable(String("axes", causality=par, variability=fixed,
                                   description=f"z-up ({frame}) or sname (x fwd, y stbd, z down)"))
    slave.register_variable(Boolean("include_static", causality=par, variability=fixed, description=static))


def register_pivot(slave, note: str) -> None:
    """Register a pythonfmu slave's fixed parameters ``pivot_x/y/z``: the centre of rotation [m],
    tank frame (``note``: its axes)."""
    from pythonfmu import Fmi2Causality, Fmi2Variability, Real

    for c in "xyz":
        slave.register_variable(Real(f"pivot_{c}", causality=Fmi2Causality.parameter,
                                     variability=Fmi2Variability.fixed,
                                     description=f"centre of rotation, {c} [m], tank frame ({note})"))


def register_motion_io(slave, outputs, input_doc=None, output_doc=_output_doc) -> None:
    """Register a pythonfmu slave's continuous Real inputs (:data:`INPUT_NAMES`: the motion, SI,
    starting at 0, kept in ``slave._in``) and then its ``outputs`` (read from ``slave._out``);
    ``input_doc`` / ``output_doc``: a variable's description by name (default: the tank FMU's)."""
    from pythonfmu import Fmi2Causality, Fmi2Variability, Real

    input_doc = input_doc or _INPUT_DOC.__getitem__
    for name in INPUT_NAMES:
        slave.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                     start=0.0, description=input_doc(name),
                                     getter=lambda n=name: slave._in[n],
                                     setter=lambda v, n=name: slave._in.__setitem__(n, float(v))))
    for name in outputs:
        slave.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                     description=output_doc(name), getter=lambda n=name: slave._out[n]))


def step_inputs(slave, model, current_time: float, step_size: float, refused: tuple[type, ...]) -> bool:
    """Set the slave's inputs on ``model`` (a co-simulation object: ``set_inputs``, ``do_step``)
    and step it from ``current_time`` by ``step_size`` [s]. False, logged to the host, where there
    is no model (fmi2Error) or it refuses the step with one of ``refused`` (fmi2Discard)."""
    if model is None:
        from pythonfmu.enums import Fmi2Status

        slave.log(f"cannot step: {slave._error or 'not initialized'}", Fmi2Status.error)
        return False
    try:
        model.set_inputs(slave._in)
        model.do_step(current_time, step_size)
    except refused as exc:
        from pythonfmu.enums import Fmi2Status

        slave.log(f"step t = {current_time:.9g} s refused: {exc}", Fmi2Status.discard)
        return False
    return True


def _quiet_warp() -> None:
    """Warp's own messages (module loads, kernel cache) to warnings only: an FMU shares the host's
    stdout, and chatter there confuses hosts that parse it."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING


# -----------------------------------------------------------------------------
# building
# -----------------------------------------------------------------------------