"""The FMU binary that runs the model in a worker process: a C host exits cleanly, statuses as FMI says."""

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("pythonfmu")
fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from warp_isph.adapters.fmu_binary import compiler  # noqa: E402

HERE = Path(__file__).resolve().parent
pytestmark = pytest.mark.skipif(compiler() is None or sys.platform != "linux",
                                reason="needs a C compiler on Linux (the FMU then keeps pythonfmu's binary)")


@pytest.fixture(scope="module")
def tank_fmu(tmp_path_factory):
    from warp_isph.adapters.fmi import build_fmu

    out = tmp_path_factory.mktemp("fmu") / "tank.fmu"
    return build_fmu("cosine-sloshing", out, ["numerics.spacing=0.005"])


def _slave(fmu):
    md = read_model_description(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="test")
    s.instantiate()
    return s, {v.name: v.valueReference for v in md.modelVariables}


@pytest.fixture(scope="module")
def ship_fmu(tmp_path_factory):
    from warp_isph.adapters.ship_fmu import build_ship_fmu

    d = tmp_path_factory.mktemp("ship")
    (d / "ship.toml").write_text('[ship]\nname = "two"\nreference_point = [0.0, 0.0, 0.0]\n\n'
                                 '[[tanks]]\nname = "fore"\ncase = "hydrostatic"\nposition = [2.0, 0.0, 0.0]\n'
                                 'set = { "numerics.spacing" = 0.005, "tank.plane" = "yz" }\n\n'
                                 '[[tanks]]\nname = "aft"\ncase = "hydrostatic"\nposition = [-2.0, 0.0, 0.0]\n'
                                 'set = { "numerics.spacing" = 0.005, "tank.plane" = "yz" }\n')
    return build_ship_fmu(d / "ship.toml", d / "ship.fmu")


@pytest.mark.parametrize("which", ["tank", "ship"])
def test_a_c_host_runs_the_fmu_without_python_and_exits_with_0(tank_fmu, ship_fmu, tmp_path, which):
    fmu = {"tank": tank_fmu, "ship": ship_fmu}[which]
    host = tmp_path / "host"
    subprocess.run([compiler(), "-O1", "-o", str(host), str(HERE / "data" / "fmi_host.c"), "-ldl"], check=True)
    unzip = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(unzip)
        md = z.read("modelDescription.xml").decode()
    assert (unzip / "resources" / "python.txt").read_text().strip() == sys.executable
    guid = re.search(r'guid="([^"]+)"', md).group(1)
    lib = next((unzip / "binaries" / "linux64").glob("*.so"))
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD")}
    res = subprocess.run([str(host), str(lib), guid, (unzip / "resources").as_uri(), "5"], capture_output=True,
                         text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "exit init: 0" in res.stdout and "steps done at t = 0.05" in res.stdout and "freed" in res.stdout


def test_fmi_statuses_bad_parameter_unknown_reference_output_write_garbage_state(tank_fmu):
    s, vr = _slave(tank_fmu)
    s.setString([vr["case"]], ["no-such-case"])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    with pytest.raises(FMICallException) as exc:
        s.exitInitializationMode()
    assert exc.value.status == 3                                        # fmi2Error, not OK then Discard
    s.freeInstance()
    s, vr = _slave(tank_fmu)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    for call in (lambda: s.getReal([987654]), lambda: s.setReal([vr["fx"]], [1.0]),
                 lambda: s.deSerializeFMUstate(b"not a state")):
        with pytest.raises(FMICallException) as exc:
            call()
        assert exc.value.status == 3                                    # fmi2Error, the host alive
    s.setReal([vr["surge_acc"]], [0.5])
    s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
    fx = s.getReal([vr["fx"]])[0]
    state = s.getFMUstate()
    data = s.serializeFMUstate(state)
    s.doStep(currentCommunicationPoint=0.01, communicationStepSize=0.01)
    after = s.getReal([vr["fx"]])[0]
    s.setFMUstate(s.deSerializeFMUstate(data))
    s.doStep(currentCommunicationPoint=0.01, communicationStepSize=0.01)
    assert s.getReal([vr["fx"]])[0] == after and fx != after              # the state round trip is exact
    s.terminate()
    s.freeInstance()


def test_worker_reads_long_and_split_lines():
    """The worker's command reader: lines split anywhere across reads, a 20 MB line (a serialized
    state), an unterminated last line: every byte through, line by line."""
    import os
    import threading

    from warp_isph.adapters.fmu_worker import commands

    r, w = os.pipe()
    msgs = [b"D 0 0.01 0 0\n", b"DZ " + b"ab" * (10 * 1024 * 1024) + b"\n", b"X\n", b"Q"]

    def writer():
        data = b"".join(msgs)
        for i in range(0, len(data), 4093):        # chunks that split the lines anywhere
            os.write(w, data[i:i + 4093])
        os.close(w)

    threading.Thread(target=writer).start()
    got = [line.encode() for line in commands(r, 200e-6)]
    os.close(r)
    assert got == msgs
