"""Give a warp_isph FMU the out-of-process binary (``fmu_shim.c``) instead of pythonfmu's in-process one.

pythonfmu's binary runs the model inside the host's process: the host must load the right
libpython, and at the host's exit pythonfmu's own finaliser reads an object its exit handlers
already freed (``finalizePythonInterpreter``, a use-after-free seen as "free(): corrupted unsorted
chunks" and exit code 134 in a C host, whatever the model imports); it also turns every Python
exception into fmi2Fatal. The shim starts the model in a Python worker process
(:mod:`warp_isph.adapters.fmu_worker`) and talks to it over pipes: the host needs no Python at
all, exits cleanly, and gets the worker's statuses (fmi2Error for bad parameters, unknown value
references and writes to outputs).

:func:`use_worker_binary` compiles the shim with the C compiler (``cc``, or ``$CC``) for the
platform the FMU is built on (Linux and macOS; elsewhere, or without a compiler, the pythonfmu
binary stays and a warning says so) and records the interpreter that built the FMU in
``resources/python.txt`` (the worker's Python; ``WARP_ISPH_FMU_PYTHON`` overrides it at run time).
"""

from __future__ import annotations

import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

log = logging.getLogger(__name__)

HERE = Path(__file__).resolve().parent
_PLATFORMS = {"Linux": ("linux64", ".so", ["-shared", "-fPIC"]), "Darwin": ("darwin64", ".dylib", ["-dynamiclib"])}


def compiler() -> str | None:
    """The C compiler to use (``$CC``, else ``cc``), None when there is none."""
    cc = os.environ.get("CC") or "cc"
    return shutil.which(cc)


def use_worker_binary(fmu: Path) -> bool:
    """Replace the FMU's binary for this platform by the compiled shim (in place); False (and a
    warning) where that is not possible, leaving the pythonfmu binary."""
    fmu = Path(fmu)
    plat = _PLATFORMS.get(platform.system())
    cc = compiler()
    if plat is None or cc is None or platform.machine() not in ("x86_64", "AMD64", "arm64", "aarch64"):
        log.warning("%s keeps pythonfmu's in-process binary (no C compiler or an unsupported platform): a C host "
                    "must load libpython, and may abort at its exit", fmu.name)
        return False
    folder, suffix, flags = plat
    with zipfile.ZipFile(fmu) as z:
        md = ET.fromstring(z.read("modelDescription.xml"))
    ident = md.find("CoSimulation").get("modelIdentifier")
    with tempfile.TemporaryDirectory(prefix="warp_isph_shim_") as tmp:
        lib = Path(tmp) / f"{ident}{suffix}"
        cmd = [cc, "-O2", *flags, "-o", str(lib), str(HERE / "fmu_shim.c"), f"-I{HERE}"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            log.warning("compiling the FMU binary failed (%s): %s keeps pythonfmu's binary", res.stderr.strip()[:300],
                        fmu.name)
            return False
        _rewrite(fmu, {f"binaries/{folder}/{ident}{suffix}": lib.read_bytes(),
                       "resources/python.txt": (sys.executable + "\n").encode()})
    return True


def _rewrite(fmu: Path, members: dict[str, bytes]) -> None:
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            if item.filename not in members:
                dst.writestr(item, src.read(item.filename))
        for name, data in members.items():
            dst.writestr(name, data)
    os.replace(tmp, fmu)
