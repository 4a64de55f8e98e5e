"""The Python side of a warp_isph FMU whose binary is ``fmu_shim.c``: one FMU instance per process.

``python -m warp_isph.adapters.fmu_worker RESOURCES`` loads the FMU's slave script from
RESOURCES (the pythonfmu slave class the FMU was built with: the same variables and value
references), then answers one command per stdin line (see ``fmu_shim.c``): log lines
``L <status> <category> <message>`` and one ``R <status> <values...>`` per command (a step's
input values and the Real outputs as the hexadecimal bytes of native doubles). The status
of a call is the worst status the slave logged during it (an error-level log makes
fmi2ExitInitializationMode return fmi2Error), fmi2Discard for a step the slave refused, and
fmi2Error (with the reason logged) for a Python exception: an unknown value reference, a write to
an output, bad state bytes. The host process never runs Python.
"""

from __future__ import annotations

import importlib.util
import os
import select
import struct
import sys
import time
import traceback
from pathlib import Path

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
_CATEGORY = {OK: "logStatusOK", WARNING: "logStatusWarning", DISCARD: "logStatusDiscard", ERROR: "logStatusError",
             FATAL: "logStatusFatal"}


def _enc(s: str) -> str:
    out = []
    for ch in str(s).encode("utf-8"):
        out.append(f"%{ch:02X}" if ch <= 32 or ch in (37, 46) or ch >= 127 else chr(ch))
    return "".join(out) + "."


def _dec(s: str) -> str:
    if s.endswith("."):
        s = s[:-1]
    raw, i = bytearray(), 0
    while i < len(s):
        if s[i] == "%" and i + 2 < len(s) + 1:
            raw.append(int(s[i + 1:i + 3], 16))
            i += 3
        else:
            raw += s[i].encode()
            i += 1
    return raw.decode("utf-8", "replace")


def _num(v) -> str:
    return repr(float(v))        # shortest round trip; 'nan', 'inf', '-inf' as the binary's strtod reads them


class Worker:
    """One FMU instance: the slave object and the FMU states the host holds."""

    def __init__(self, resources: Path, out):
        self.resources, self.out = resources, out
        self.slave = None
        self.states: dict[int, object] = {}
        self.next_state = 1
        self.last_step = OK
        self.inputs: list[int] = []
        self.outputs: list[int] = []
        self._setters: dict = {}
        self._getters: list = []
        self._out_format = "=0d"

    def _slave_class(self):
        sys.path.insert(0, str(self.resources))
        from pythonfmu import Fmi2Slave

        for script in sorted(self.resources.glob("*.py")):
            spec = importlib.util.spec_from_file_location(script.stem, script)
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            for value in vars(module).values():
                if isinstance(value, type) and issubclass(value, Fmi2Slave) and value.__module__ == module.__name__:
                    return value
        raise RuntimeError(f"no FMU slave class in {self.resources}")

    def _logs(self) -> int:
        worst = OK
        queue = getattr(self.slave, "log_queue", None) if self.slave is not None else None
        while queue:
            item = queue.pop(0)
            status, category, msg = _log_fields(item)
            worst = max(worst, status)
            self.out.write(f"L {status} {_enc(category or _CATEGORY.get(status, 'logAll'))} {_enc(msg)}\n")
        return worst

    def reply(self, status: int, values=()) -> None:
        status = max(status, self._logs())
        self.out.write("R " + " ".join([str(status), *map(str, values)]) + "\n")
        self.out.flush()

    def log(self, status: int, msg: str) -> None:
        self.out.write(f"L {status} {_enc(_CATEGORY[status])} {_enc(msg)}\n")

    def handle(self, line: str) -> bool:
        words = line.split()
        if not words:
            return True
        cmd, args = words[0], words[1:]
        if cmd == "Q":
            return False
        try:
            self._handle(cmd, args)
        except Exception as exc:  # noqa: BLE001 - every failure is a status for the host, never a crash
            self.log(ERROR, f"{cmd}: {type(exc).__name__}: {exc}")
            self.reply(ERROR)
        return True

    def _handle(self, cmd: str, args: list[str]) -> None:
        s = self.slave
        if cmd == "D":                       # t h noSetPrior, then the inputs set since the last call
            n = int(args[3])
            setters = self._setters          # the binary sends only the Real inputs it listed at "I"
            if n:
                for vr, value in zip(args[4:4 + n], struct.unpack(f"={n}d", bytes.fromhex(args[4 + n]))):
                    setters[int(vr)](value)
            ok = s.do_step(float(args[0]), float(args[1]))
            self.last_step = OK if ok or ok is None else DISCARD
            self.reply(self.last_step, [self._outputs()])
        elif cmd == "I":
            from pythonfmu import Fmi2Causality, Real

            self.slave = self._slave_class()(instance_name=_dec(args[0]), resources=str(self.resources))
            reals = [(vr, v) for vr, v in self.slave.vars.items() if isinstance(v, Real)]
            self.inputs = [vr for vr, v in reals if v.causality == Fmi2Causality.input and v.setter is not None]
            self.outputs = [vr for vr, v in reals if v.causality == Fmi2Causality.output]
            self._setters = {vr: self.slave.vars[vr].setter for vr in self.inputs}   # the step's fast path
            self._getters = [self.slave.vars[vr].getter for vr in self.outputs]
            self._out_format = f"={len(self.outputs)}d"
            self.reply(OK, [str(len(self.inputs)), *map(str, self.inputs), str(len(self.outputs)),
                            *map(str, self.outputs)])
        elif cmd == "G":
            self.reply(OK)
        elif cmd == "S":
            stop = float(args[4]) if int(args[3]) else None
            tol = float(args[1]) if int(args[0]) else None
            s.setup_experiment(float(args[2]), stop, tol)
            self.reply(OK)
        elif cmd == "E":
            s.enter_initialization_mode()
            self.reply(OK)
        elif cmd == "X":
            s.exit_initialization_mode()
            self.reply(OK, [self._outputs()])
        elif cmd == "T":
            s.terminate()
            self.reply(OK)
        elif cmd == "Z":
            self.log(ERROR, "fmi2Reset is not supported: free the instance and instantiate again")
            self.reply(ERROR)
        elif cmd in ("GR", "GI", "GB", "GS"):
            vrs = [int(v) for v in args[1:1 + int(args[0])]]
            self._check_vrs(vrs)
            get = {"GR": s.get_real, "GI": s.get_integer, "GB": s.get_boolean, "GS": s.get_string}[cmd]
            values = get(vrs)
            fmt = {"GR": _num, "GI": lambda v: str(int(v)), "GB": lambda v: "1" if v else "0", "GS": _enc}[cmd]
            self.reply(OK, [fmt(v) for v in values])
        elif cmd in ("SR", "SI", "SB", "SS"):
            n = int(args[0])
            vrs = [int(v) for v in args[1:1 + n]]
            raw = args[1 + n:1 + 2 * n]
            self._check_vrs(vrs, settable=True)
            conv = {"SR": float, "SI": int, "SB": lambda v: v == "1", "SS": _dec}[cmd]
            {"SR": s.set_real, "SI": s.set_integer, "SB": s.set_boolean, "SS": s.set_string}[cmd](
                vrs, [conv(v) for v in raw])
            self.reply(OK)
        elif cmd == "ST":
            kind = int(args[0])
            if kind == 0:                       # fmi2DoStepStatus: the last step's (no asynchronous steps here)
                self.reply(OK, [str(self.last_step)])
            else:
                self.reply(DISCARD)
        elif cmd == "GF":
            state = s._get_fmu_state()
            sid = int(args[0]) or self.next_state
            self.next_state = max(self.next_state, sid + 1)
            self.states[sid] = state
            self.reply(OK, [str(sid)])
        elif cmd == "SF":
            s._set_fmu_state(self.states[int(args[0])])
            self.reply(OK)
        elif cmd == "FF":
            self.states.pop(int(args[0]), None)
            self.reply(OK)
        elif cmd == "SZ":
            self.reply(OK, [bytes(s._fmu_state_to_bytes(self.states[int(args[0])])).hex()])
        elif cmd == "DZ":
            state = s._fmu_state_from_bytes(bytes.fromhex(args[0] if args else ""))
            sid = self.next_state
            self.next_state += 1
            self.states[sid] = state
            self.reply(OK, [str(sid)])
        else:
            self.log(ERROR, f"unknown command {cmd!r}")
            self.reply(ERROR)

    def _outputs(self) -> str:
        """The Real outputs' values as the hexadecimal bytes of native doubles, "." for none (the
        shim answers fmi2GetReal of outputs from them)."""
        return struct.pack(self._out_format, *[get() for get in self._getters]).hex() or "."

    def _check_vrs(self, vrs: list[int], settable: bool = False) -> None:
        from pythonfmu import Fmi2Causality

        for vr in vrs:
            var = self.slave.vars.get(vr)
            if var is None:
                raise KeyError(f"value reference {vr} is not a variable of this FMU")
            if settable and (var.causality == Fmi2Causality.output or var.setter is None):
                raise ValueError(f"variable {var.name} (value reference {vr}) cannot be set: it is an "
                                 f"{var.causality.name}")


def _log_fields(item) -> tuple[int, str | None, str]:
    """(status, category, message) of an entry of a pythonfmu slave's log queue."""
    if isinstance(item, (tuple, list)):
        parts = list(item)
    else:
        parts = [getattr(item, n, None) for n in ("status", "category", "msg")]
    status = next((int(p.value if hasattr(p, "value") else p) for p in parts
                   if hasattr(p, "value") or isinstance(p, int)), OK)
    texts = [p for p in parts if isinstance(p, str)]
    msg = texts[-1] if texts else ""
    category = texts[0] if len(texts) > 1 else None
    return status, category, msg


def _spin_seconds() -> float:
    """How long to poll for the next command before a blocking read [s] (``WARP_ISPH_FMU_SPIN_US``,
    default 200 µs, as the binary's wait for an answer)."""
    raw = os.environ.get("WARP_ISPH_FMU_SPIN_US", "").strip()
    try:
        return max(0, int(raw)) * 1e-6 if raw else 200e-6      # whole microseconds, as the binary reads it
    except ValueError:
        return 200e-6


def commands(fd: int, spin_s: float):
    """The lines arriving on ``fd`` (str, newline kept) until its end. A command that follows the
    last answer within ``spin_s`` [s] is polled for instead of waited on in a blocking read (two
    scheduler wake-ups less per call: a reduced-order model's step costs tens of microseconds);
    after a longer pause the next read blocks at once (a slow master costs no polling)."""
    buf, scanned, spin = bytearray(), 0, spin_s > 0.0
    while True:
        nl = buf.find(b"\n", scanned)           # only the bytes not searched yet: a long line (a
        if nl >= 0:                             # serialized state) costs linear time
            line = bytes(buf[:nl + 1])
            del buf[:nl + 1]
            scanned = 0
            yield line.decode("utf-8", "replace")
            continue
        scanned = len(buf)
        start = time.perf_counter()
        if spin:
            while not select.select([fd], [], [], 0)[0] and time.perf_counter() - start < spin_s:
                pass
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            if buf:
                yield bytes(buf).decode("utf-8", "replace")
            return
        if spin_s > 0.0:
            spin = time.perf_counter() - start <= spin_s
        buf += chunk


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = sys.stdout
    sys.stdout = sys.stderr          # anything the model prints goes to stderr, not into the protocol
    worker = Worker(Path(argv[0]), out)
    for line in commands(sys.stdin.fileno(), _spin_seconds()):
        try:
            if not worker.handle(line):
                break
        except BrokenPipeError:
            break
        except Exception:  # noqa: BLE001 - keep answering
            traceback.print_exc()
            worker.reply(FATAL)
    return 0


if __name__ == "__main__":
    sys.exit(main())
