"""Building FMUs: the tank FMU of a case (:func:`build_fmu`), any pythonfmu slave script
(:func:`build_script_fmu`: units, default experiment, OSP model description, the worker binary)."""

from __future__ import annotations

import json
import logging
import os
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence
from xml.etree import ElementTree as ET

from warp_isph.adapters.fmi import (CONFIG_NAME, COG_NAMES, INPUT_NAMES, MODEL_NAME, SLAVE_MODULE, _plain_case_data,
                                    output_names, prepare_case)
from warp_isph.adapters.fmu_slave import _SLAVE_SCRIPT
from warp_isph.errors import CaseError

if TYPE_CHECKING:
    OspGroup = tuple[str, str, Sequence[str], str]     # (element, name, variables, unit)

log = logging.getLogger("warp_isph.adapters.fmi")

# unit name -> SI base-unit exponents (FMI 2.0 BaseUnit attributes)
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.m/m": {"kg": 1, "m": 1, "s": -2},
    "Pa": {"kg": 1, "m": -1, "s": -2},
}


def input_unit(name: str) -> str:
    """Unit of an input variable (:data:`INPUT_NAMES`)."""
    base = name.split("_")[0]
    angular = base in ("roll", "pitch", "yaw")
    suffix = {"vel": "/s", "acc": "/s2"}.get(name.split("_")[-1], "") if "_" in name else ""
    return ("rad" if angular else "m") + suffix


def _load_units(dim: int) -> tuple[str, str]:
    return ("N", "N.m") if dim == 3 else ("N/m", "N.m/m")


def build_fmu(case: str | Path, output: str | Path = "tank.fmu", overrides: Sequence[str] = ()) -> Path:
    """Build the FMI 2.0 co-simulation FMU of ``case`` (a built-in name or a TOML path) with the
    ``table.key=value`` ``overrides`` applied; returns the FMU's path.

    Also writes ``WarpIsphTank_OspModelDescription.xml`` (the OSP variable
    groups, :func:`osp_groups`) beside the FMU. The case (with the overrides)
    travels inside the FMU; its ``case`` parameter starts as the name or path
    given here. CaseError for a bad case, override or file name, ImportError
    without pythonfmu.
    """
    from warp_isph.case import Case

    output = Path(output)
    if output.suffix != ".fmu":
        raise CaseError(f"-o {output}: the FMU's file name must end in .fmu")
    base = Case.load(case, list(overrides))
    data = _plain_case_data(prepare_case(base).data)
    waves = [p["name"] for p in data["output"]["probes"]]
    pressures = [p["name"] for p in data["output"]["pressure_probes"]]
    dim = len(data["tank"]["size"])
    plane = data["tank"]["plane"] if dim == 2 else "xyz"
    config = {
        "format": 1,
        "case_parameter": str(case),
        "case_source": base.source,
        "case_data": data,
        "overrides": list(overrides),
        "wave_probes": waves,
        "pressure_probes": pressures,
        "reference_point": list(data["tank"]["reference_point"]),
        "dim": dim,
        "plane": plane,
        "device": "cpu",
    }
    force_unit, moment_unit = _load_units(dim)
    units = {n: variable_unit(n, force_unit, moment_unit) for n in
             ("spacing", "pivot_x", "pivot_y", "pivot_z", *INPUT_NAMES, *output_names(waves, pressures))}
    built = build_slave_fmu(_SLAVE_SCRIPT.format(model_name=MODEL_NAME), SLAVE_MODULE, {CONFIG_NAME: config}, output,
                            units, osp=osp_groups(dim),
                            description=f"warp_isph tank: {base.name} ({'2D ' + plane if dim == 2 else '3D'}); "
                                        f"{base.data['description']}",
                            default_experiment={"startTime": 0.0, "stopTime": data["numerics"]["end_time"],
                                                "stepSize": data["output"]["interval"]})
    log.info("wrote %s (%s, %d outputs)", built, base.name, len(output_names(waves, pressures)))
    return built


def build_slave_fmu(script_text: str, module: str, configs: Mapping[str, dict], output: str | Path,
                    units: Mapping[str, str], *, files: Mapping[str, str] | None = None, **options) -> Path:
    """An FMU of a slave script given as text: the script (``<module>.py``), the JSON ``configs``
    (file name -> data) and further text ``files`` (file name -> text) go into its resources;
    ``options`` are those of :func:`build_script_fmu` (state on)."""
    with tempfile.TemporaryDirectory(prefix="warp_isph_fmu_") as tmp:
        tmp = Path(tmp)
        script = tmp / f"{module}.py"
        script.write_text(script_text)
        extra = []
        for name, data in configs.items():
            (tmp / name).write_text(json.dumps(data, indent=1))
            extra.append(tmp / name)
        for name, text in (files or {}).items():
            (tmp / name).write_text(text)
            extra.append(tmp / name)
        return build_script_fmu(script, output, units, project_files=extra, state=True, **options)


def build_script_fmu(script: str | Path, output: str | Path, units: Mapping[str, str], *,
                     project_files: Sequence[str | Path] = (), osp: Sequence[OspGroup] | None = None,
                     state: bool = False, description: str | None = None,
                     default_experiment: dict | None = None,
                     unit_definitions: Mapping[str, Mapping[str, int]] | None = None) -> Path:
    """Build an FMI 2.0 co-simulation FMU from a pythonfmu slave script and complete it.

    Runs ``pythonfmu.FmuBuilder.build_FMU`` (``state``: declare
    ``canGetAndSetFMUstate`` and ``canSerializeFMUstate``), then
    :func:`fix_model_description` with ``units`` (variable name -> unit of
    :data:`UNITS` or ``unit_definitions``), and with ``osp`` (groups as for
    :func:`write_osp_model_description`) writes
    ``<modelName>_OspModelDescription.xml`` beside the FMU. Leaves ``sys.path``
    and ``sys.modules`` as they were (pythonfmu adds the script's folder and
    module). Returns the FMU's path. ImportError without pythonfmu; ValueError for a unit
    without a definition.
    """
    try:
        from pythonfmu import FmuBuilder
    except ImportError as exc:
        raise ImportError(f"building an FMU needs pythonfmu (pip install warp-isph[fmi]): {exc}") from None
    script, output = Path(script), Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True} if state else {}
    path_before = list(sys.path)
    try:
        built = Path(FmuBuilder.build_FMU(script, dest=output, project_files=list(project_files), **options))
    finally:
        sys.path[:] = path_before
        sys.modules.pop(script.stem, None)
    md = _read_zip_member(built, "modelDescription.xml")
    fixed = fix_model_description(md, units, description=description, default_experiment=default_experiment,
                                  unit_definitions=unit_definitions)
    _replace_zip_member(built, "modelDescription.xml", fixed)
    if os.environ.get("WARP_ISPH_FMU_BINARY", "worker") != "pythonfmu":
        from warp_isph.adapters.fmu_binary import use_worker_binary

        use_worker_binary(built)    # the model in a worker process: no libpython in the host, FMI statuses
    if osp:
        name = ET.fromstring(fixed).get("modelName")
        write_osp_model_description(built.parent / f"{name}_OspModelDescription.xml", osp)
    return built


def _read_zip_member(path: Path, name: str) -> bytes:
    with zipfile.ZipFile(path) as zf:
        return zf.read(name)


def _replace_zip_member(path: Path, name: str, data: bytes) -> None:
    tmp = path.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            dst.writestr(item, data if item.filename == name else src.read(item.filename))
    shutil.move(tmp, path)


def fix_model_description(xml: bytes, units: Mapping[str, str], *, description: str | None = None,
                          default_experiment: dict | None = None,
                          unit_definitions: Mapping[str, Mapping[str, int]] | None = None) -> bytes:
    """Complete a pythonfmu 0.7 modelDescription.xml.

    Adds the ``unit`` of each Real variable named in ``units`` (unit names of
    :data:`UNITS` or of ``unit_definitions``: name -> SI base-unit exponents)
    and their ``UnitDefinitions``; writes
    ``ModelStructure/Outputs`` with ``dependencies=""`` (no direct
    feed-through) and the ``ModelStructure/InitialUnknowns`` pythonfmu omits
    (one per output); sets the model's ``description`` and a
    ``DefaultExperiment`` (startTime, stopTime, stepSize) when given. The result
    passes ``fmpy.validation.validate_fmu`` with no messages.
    """
    root = ET.fromstring(xml)
    if description:
        root.set("description", description)
    used: list[str] = []
    variables = root.find("ModelVariables")
    outputs: list[int] = []
    for index, sv in enumerate(variables.findall("ScalarVariable"), start=1):
        name = sv.get("name")
        unit = units.get(name)
        real = sv.find("Real")
        if real is not None and unit is not None:
            real.set("unit", unit)
            if unit not in used:
                used.append(unit)
        if sv.get("causality") == "output":
            outputs.append(index)
    # UnitDefinitions (after LogCategories, before DefaultExperiment / ModelVariables)
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    known = {**UNITS, **(unit_definitions or {})}
    unit_defs = ET.Element("UnitDefinitions")
    for u in used:
        if u not in known:
            raise ValueError(f"unit {u!r} has no definition; known: {', '.join(known)}")
        ue = ET.SubElement(unit_defs, "Unit", name=u)
        ET.SubElement(ue, "BaseUnit", {k: str(v) for k, v in known[u].items()})
    children = list(root)
    pos = next((i for i, c in enumerate(children) if c.tag in ("TypeDefinitions", "LogCategories",
                                                               "DefaultExperiment", "ModelVariables")), len(children))
    if used:
        root.insert(pos, unit_defs)
    if default_experiment:
        for old in root.findall("DefaultExperiment"):
            root.remove(old)
        de = ET.Element("DefaultExperiment", {k: f"{v:.16g}" for k, v in default_experiment.items()})
        root.insert(list(root).index(root.find("ModelVariables")), de)
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    if outputs:
        out_el = ET.SubElement(structure, "Outputs")
        for i in outputs:
            ET.SubElement(out_el, "Unknown", index=str(i), dependencies="")
        init_el = ET.SubElement(structure, "InitialUnknowns")
        for i in outputs:
            ET.SubElement(init_el, "Unknown", index=str(i))
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def variable_unit(name: str, force_unit: str = "N", moment_unit: str = "N.m") -> str | None:
    """Unit of a tank FMU variable (None for strings and booleans)."""
    if name in INPUT_NAMES:
        return input_unit(name)
    if name in ("fx", "fy", "fz"):
        return force_unit
    if name in ("mx", "my", "mz"):
        return moment_unit
    if name in COG_NAMES or name.startswith("eta_") or name in ("spacing", "pivot_x", "pivot_y", "pivot_z"):
        return "m"
    if name.startswith("p_"):
        return "Pa"
    return None


def osp_groups(dim: int = 3) -> list[tuple[str, str, tuple[str, ...], str]]:
    """The OSP variable groups of the tank FMU: (element, name, variables, unit)."""
    force_unit, moment_unit = _load_units(dim)
    return [
        ("Force", "liquid_force", ("fx", "fy", "fz"), force_unit),
        ("Torque", "liquid_moment", ("mx", "my", "mz"), moment_unit),
        ("LinearDisplacement", "tank_linear_displacement", ("surge", "sway", "heave"), "m"),
        ("AngularDisplacement", "tank_angular_displacement", ("roll", "pitch", "yaw"), "rad"),
        ("LinearVelocity", "tank_linear_velocity", ("surge_vel", "sway_vel", "heave_vel"), "m/s"),
        ("AngularVelocity", "tank_angular_velocity", ("roll_vel", "pitch_vel", "yaw_vel"), "rad/s"),
        ("Generic", "tank_linear_acceleration", ("surge_acc", "sway_acc", "heave_acc"), "m/s2"),
        ("Generic", "tank_angular_acceleration", ("roll_acc", "pitch_acc", "yaw_acc"), "rad/s2"),
        ("Generic", "liquid_cog", COG_NAMES, "m"),
    ]


def write_osp_model_description(path: str | Path, groups: Sequence[OspGroup]) -> Path:
    """Write an OSP model description (``<ModelName>_OspModelDescription.xml``, OSP-IS format):
    ``UnitDefinitions`` and one ``VariableGroups`` element per group.

    groups: (element, name, variables, unit) tuples, e.g. :func:`osp_groups`
    for the tank FMU: Force / Torque (outputs, the liquid on the tank),
    LinearDisplacement / AngularDisplacement and LinearVelocity /
    AngularVelocity (inputs, the tank motion), Generic groups for the
    accelerations and the liquid centre of gravity. libcosim looks for the
    file beside the FMU, named after the FMU's modelName. Units must be in :data:`UNITS`
    (KeyError otherwise). Returns ``path``.
    """
    ns = "http://opensimulationplatform.com/MSMI/OSPModelDescription"
    root = ET.Element("OspModelDescription", {"xmlns": ns, "version": "0.1"})
    units = ET.SubElement(root, "UnitDefinitions")
    for u in dict.fromkeys(g[3] for g in groups):
        ue = ET.SubElement(units, "Unit", name=u)
        ET.SubElement(ue, "BaseUnit", {k: str(v) for k, v in UNITS[u].items()})
    vg = ET.SubElement(root, "VariableGroups")

    def group(parent, tag, name, variables, unit):
        el = ET.SubElement(parent, tag, name=name)
        for v in variables:
            ET.SubElement(el, "Variable", ref=v, unit=unit)
        return el

    for tag, name, variables, unit in groups:
        group(vg, tag, name, variables, unit)
    ET.indent(root)
    path = Path(path)
    path.write_bytes(b'<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="utf-8"))
    return path
