"""Export a CasADi ODE model as an FMI 2.0 FMU for Model Exchange and Co-Simulation.

The FMU holds CasADi-generated C code of the model, the generic wrapper ``c/fmi2_wrapper.c``
and the header ``fmu_model.h`` that adapts the wrapper to the model.  They form one
translation unit (the wrapper includes the CasADi source), compiled into a shared library
that needs only libc and libm and exports only the ``fmi2*`` functions.  The sources are
listed in the model description (``<SourceFiles>``), so ``fmpy compile`` can rebuild the
binary elsewhere.

Variables are Reals whose value reference is their position in the array
``x | der(x) | u | y | p | cs_step`` (see ``c/fmi2_wrapper.c``); outputs that are states
are exposed as the state variables themselves.  Directional derivatives
(``fmi2GetDirectionalDerivative``) come from CasADi's forward mode::

    [d der(x); d y] = d(ode, out)/d(x, u, p) . [dx; du; dp]

Co-Simulation integrates with fixed-step RK4 at the parameter ``cs_step``; the tolerance
given to ``fmi2SetupExperiment`` is not used (the model description says so), a stop time
given there is enforced.  Units are defined with their ``BaseUnit`` (:mod:`.units`) and
``rad`` has the display unit ``deg``; the ``DefaultExperiment`` is the spec's experiment.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import pathlib
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from xml.sax.saxutils import escape

import casadi
import fmpy

from .spec import CS_STEP_NAME, FmuModelSpec
from .units import ANGLE_DISPLAY, base_unit

_WRAPPER = pathlib.Path(__file__).with_name("c") / "fmi2_wrapper.c"
_FMI_HEADERS = pathlib.Path(fmpy.__file__).with_name("c-code")
_CFLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Wl,-z,defs")
_GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_CS_NOTE = ("Co-Simulation integrates with fixed-step RK4 at the parameter cs_step (inputs "
            "held over the communication step); the tolerance of fmi2SetupExperiment is not "
            "used.")
_CS_STEP_DESCRIPTION = ("internal fixed step of the RK4 integrator of fmi2DoStep "
                        "(Co-Simulation; replaces a tolerance)")


@dataclass(frozen=True)
class _Variable:
    name: str
    causality: str
    variability: str
    initial: str | None = None
    start: float | None = None
    derivative: int | None = None
    description: str = ""


def _variables(spec: FmuModelSpec, own_outputs: list[str]) -> list[_Variable]:
    """All model variables, ordered by value reference (= index - 1)."""
    text = spec.descriptions.get
    states = [_Variable(n, "output" if n in spec.output_names else "local", "continuous",
                        "exact", float(v), description=text(n, f"state {n}"))
              for n, v in zip(spec.state_names, spec.x0)]
    derivatives = [_Variable(f"der({n})", "local", "continuous", "calculated", derivative=i + 1,
                             description=text(f"der({n})", f"time derivative of {n}"))
                   for i, n in enumerate(spec.state_names)]
    inputs = [_Variable(n, "input", "continuous", start=float(v), description=text(n, ""))
              for n, v in zip(spec.input_names, spec.u0)]
    outputs = [_Variable(n, "output", "continuous", "calculated", description=text(n, ""))
               for n in own_outputs]
    parameters = [_Variable(n, "parameter", "tunable", start=float(v), description=text(n, ""))
                  for n, v in zip(spec.parameter_names, spec.p0)]
    cs_step = _Variable(CS_STEP_NAME, "parameter", "fixed", start=float(spec.cs_step),
                        description=text(CS_STEP_NAME, _CS_STEP_DESCRIPTION))
    return states + derivatives + inputs + outputs + parameters + [cs_step]


def _dependencies(expr, knowns) -> list[list[int]]:
    """Per element of ``expr``, the sorted variable indices it structurally depends on.

    ``knowns`` is a list of ``(symbols, index_of_first)`` pairs.
    """
    deps = [set() for _ in range(expr.numel())]
    for sym, first in knowns:
        rows, cols = casadi.jacobian(expr, sym).sparsity().get_triplet()
        for r, c in zip(rows, cols):
            deps[r].add(first + c)
    return [sorted(d) for d in deps]


def _model_structure(variables, x, u, p, xdot, y_own) -> list[str]:
    nx, nu, ny = x.numel(), u.numel(), y_own.numel()
    ix, iu, iy, ip = 1, 2 * nx + 1, 2 * nx + nu + 1, 2 * nx + nu + ny + 1
    dx_deps = _dependencies(xdot, [(x, ix), (u, iu)])
    y_deps = _dependencies(y_own, [(x, ix), (u, iu)])
    init_deps = _dependencies(casadi.vertcat(xdot, y_own), [(x, ix), (u, iu), (p, ip)])
    outputs = [(i + 1, [i + 1]) for i in range(nx) if variables[i].causality == "output"]
    outputs += [(iy + k, d) for k, d in enumerate(y_deps)]
    derivatives = [(ix + nx + i, d) for i, d in enumerate(dx_deps)]
    initial = [(ix + nx + i, d) for i, d in enumerate(init_deps[:nx])]
    initial += [(iy + k, d) for k, d in enumerate(init_deps[nx:])]
    lines = ["  <ModelStructure>"]
    for tag, unknowns in (("Outputs", outputs), ("Derivatives", derivatives),
                          ("InitialUnknowns", initial)):
        if unknowns:
            lines.append(f"    <{tag}>")
            lines += [f'      <Unknown index="{i}" dependencies="{" ".join(map(str, d))}"/>'
                      for i, d in unknowns]
            lines.append(f"    </{tag}>")
    lines.append("  </ModelStructure>")
    return lines


def _attr(value) -> str:
    return '"' + escape(str(value), {'"': "&quot;"}) + '"'


def _unit_definitions(units: set[str]) -> list[str]:
    """``<UnitDefinitions>``: every unit with its ``BaseUnit``; ``rad`` displayed in deg."""
    if not units:
        return []
    lines = ["  <UnitDefinitions>"]
    for unit in sorted(units):
        lines += [f"    <Unit name={_attr(unit)}>", f"      {base_unit(unit).xml()}"]
        if unit == "rad":
            name, factor = ANGLE_DISPLAY
            lines.append(f'      <DisplayUnit name="{name}" factor="{factor!r}"/>')
        lines.append("    </Unit>")
    return lines + ["  </UnitDefinitions>"]


def _default_experiment(spec) -> str:
    e = spec.experiment
    attrs = {"startTime": e.start_time, "stopTime": e.stop_time, "tolerance": e.tolerance,
             "stepSize": e.step_size if e.step_size is not None else spec.cs_step}
    text = "".join(f' {k}="{float(v)!r}"' for k, v in attrs.items() if v is not None)
    return f"  <DefaultExperiment{text}/>"


def _model_description(spec, variables, structure) -> str:
    mid = spec.model_identifier
    description = spec.description.strip()
    description += ("" if not description or description.endswith(".") else ".") + " " + _CS_NOTE
    tool = (f"hrisim {importlib.metadata.version('hrisim')} "
            f"with CasADi {casadi.__version__} code generation")
    # the wrapper includes the CasADi source: one translation unit
    sources = ["    <SourceFiles>", '      <File name="fmi2_wrapper.c"/>', "    </SourceFiles>"]
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        (f'<fmiModelDescription fmiVersion="2.0" modelName={_attr(spec.model_name)}'
         f" guid={_attr(_GUID_PLACEHOLDER)} description={_attr(description)}"
         f' generationTool={_attr(tool)} variableNamingConvention="structured"'
         ' numberOfEventIndicators="0">'),
        (f'  <ModelExchange modelIdentifier="{mid}" completedIntegratorStepNotNeeded="true"'
         ' canGetAndSetFMUstate="true" canSerializeFMUstate="true"'
         ' providesDirectionalDerivative="true">'),
        *sources,
        "  </ModelExchange>",
        (f'  <CoSimulation modelIdentifier="{mid}" canHandleVariableCommunicationStepSize="true"'
         ' canGetAndSetFMUstate="true" canSerializeFMUstate="true"'
         ' providesDirectionalDerivative="true">'),
        *sources,
        "  </CoSimulation>",
    ]
    lines += _unit_definitions(set(spec.units.values()))
    lines += [
        "  <LogCategories>",
        '    <Category name="logStatusError" description="Errors (always reported)"/>',
        '    <Category name="logCalls" description="Every call of an fmi2 function"/>',
        "  </LogCategories>",
        _default_experiment(spec),
        "  <ModelVariables>",
    ]
    for vr, v in enumerate(variables):
        head = f"    <ScalarVariable name={_attr(v.name)} valueReference=\"{vr}\""
        if v.description:
            head += f" description={_attr(v.description)}"
        head += f' causality="{v.causality}" variability="{v.variability}"'
        if v.initial:
            head += f' initial="{v.initial}"'
        real = "<Real"
        if v.start is not None:
            real += f' start="{v.start!r}"'
        if v.derivative is not None:
            real += f' derivative="{v.derivative}"'
        if v.name in spec.units:
            real += f" unit={_attr(spec.units[v.name])}"
            if spec.units[v.name] == "rad":
                real += f' displayUnit="{ANGLE_DISPLAY[0]}"'
        lines += [f"    <!-- index {vr + 1} -->", head + ">", f"      {real}/>",
                  "    </ScalarVariable>"]
    lines.append("  </ModelVariables>")
    lines += structure
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"


def _config_header(spec, variables, casadi_name, ny) -> str:
    mid = spec.model_identifier
    names = ",\n    ".join(f'"{v.name}"' for v in variables)
    start = ",\n    ".join(repr(v.start if v.start is not None else 0.0) for v in variables)
    sizes = "".join(f"#define MODEL_{fn.upper()}_SZ_{kind} {mid}_{fn}_SZ_{kind}\n"
                    for fn in ("ode", "out", "fwd") for kind in ("ARG", "RES", "IW", "W"))
    return (
        f"/* Definitions of the model {mid} for fmi2_wrapper.c */\n"
        "#ifndef FMU_MODEL_H\n#define FMU_MODEL_H\n\n"
        f'#include "{casadi_name}.h"\n'
        f'#define MODEL_CASADI_SOURCE "{casadi_name}.c"\n\n'
        f'#define MODEL_GUID "{_GUID_PLACEHOLDER}"\n'
        f"#define NX {len(spec.state_names)}\n#define NU {len(spec.input_names)}\n"
        f"#define NY {ny}\n#define NP {len(spec.parameter_names)}\n\n"
        f"#define MODEL_ODE {mid}_ode\n#define MODEL_OUT {mid}_out\n"
        f"#define MODEL_FWD {mid}_fwd\n{sizes}\n"
        "/* by value reference */\n"
        f"static const char *const model_names[] = {{\n    {names}\n}};\n\n"
        f"static const double model_start[] = {{\n    {start}\n}};\n\n"
        "#endif\n"
    )


def _casadi_sources(spec, x, u, p, xdot, y_own, name) -> dict[str, str]:
    mid = spec.model_identifier
    gen = casadi.CodeGenerator(name, {"with_header": True, "with_export": False,
                                      "prefix": f"{mid}_casadi"})
    gen.add(casadi.Function(f"{mid}_ode", [x, u, p], [xdot]))
    gen.add(casadi.Function(f"{mid}_out", [x, u, p], [y_own]))
    # forward mode: (der(x), y) in the direction (dx, du, dp)
    seeds = [casadi.SX.sym(f"d{k}", v.numel()) for k, v in zip("xup", (x, u, p))]
    known, direction = casadi.vertcat(x, u, p), casadi.vertcat(*seeds)
    gen.add(casadi.Function(f"{mid}_fwd", [x, u, p, *seeds],
                            [casadi.jtimes(xdot, known, direction),
                             casadi.jtimes(y_own, known, direction)]))
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(tmp + os.sep)
        return {f"sources/{name}{ext}": pathlib.Path(tmp, name + ext).read_text()
                for ext in (".c", ".h")}


def _files(spec: FmuModelSpec) -> dict[str, bytes]:
    """modelDescription.xml and sources/*, by path inside the FMU."""
    x, u, p, xdot, y = spec.expressions()
    own = [k for k, n in enumerate(spec.output_names) if n not in spec.state_names]
    y_own = casadi.vertcat(*[y[k] for k in own]) if own else casadi.SX(0, 1)
    variables = _variables(spec, [spec.output_names[k] for k in own])
    casadi_name = f"{spec.model_identifier}_casadi"
    structure = _model_structure(variables, x, u, p, xdot, y_own)
    text = {
        "modelDescription.xml": _model_description(spec, variables, structure),
        "sources/fmu_model.h": _config_header(spec, variables, casadi_name, len(own)),
        "sources/fmi2_wrapper.c": _WRAPPER.read_text(),
        **_casadi_sources(spec, x, u, p, xdot, y_own, casadi_name),
    }
    digest = _digest({k: v.encode() for k, v in text.items()})
    guid = "{" + str(uuid.UUID(bytes=bytes.fromhex(digest)[:16])) + "}"
    return {k: v.replace(_GUID_PLACEHOLDER, guid).encode() for k, v in text.items()}


def _digest(files: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name] + b"\0")
    return h.hexdigest()


def build_fingerprint(spec: FmuModelSpec) -> str:
    """Content hash of everything the FMU is built from.

    Parameters
    ----------
    spec : FmuModelSpec
        The model.

    Returns
    -------
    str
        SHA-256 (hex) of the generated sources, the model description, the compiler and its
        flags, and the target platform; equal fingerprints give equivalent FMUs.
    """
    files = _files(spec)
    files["build"] = " ".join((fmpy.platform, _compiler(), *_CFLAGS)).encode()
    return _digest(files)


def export_fmu(spec: FmuModelSpec, out_path, build_dir=None) -> pathlib.Path:
    """Generate, compile and zip an FMI 2.0 FMU (Model Exchange and Co-Simulation).

    Parameters
    ----------
    spec : FmuModelSpec
        The model.
    out_path : str or os.PathLike
        The ``.fmu`` file to write (replaced atomically).
    build_dir : str or os.PathLike, optional
        Directory for the build products (the unzipped FMU is kept in
        ``<build_dir>/<modelIdentifier>.fmu-build``); a temporary directory by default.

    Returns
    -------
    pathlib.Path
        ``out_path``.

    Raises
    ------
    RuntimeError
        If the platform is not Linux or the compiler fails.
    """
    if fmpy.platform != "linux64":
        raise RuntimeError(f"FMU export builds linux64 binaries only, not {fmpy.platform}")
    out_path = pathlib.Path(out_path)
    files = _files(spec)
    with tempfile.TemporaryDirectory() as tmp:
        stage = pathlib.Path(build_dir or tmp) / f"{spec.model_identifier}.fmu-build"
        for name, content in files.items():
            (stage / name).parent.mkdir(parents=True, exist_ok=True)
            (stage / name).write_bytes(content)
        lib = f"binaries/{fmpy.platform}/{spec.model_identifier}{fmpy.sharedLibraryExtension}"
        (stage / lib).parent.mkdir(parents=True, exist_ok=True)
        _compile(stage / "sources", stage / lib)
        files[lib] = (stage / lib).read_bytes()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    part = out_path.with_name(out_path.name + ".part")
    with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files, key=lambda n: (n != "modelDescription.xml", n)):
            info = zipfile.ZipInfo(name, _ZIP_DATE)
            info.external_attr = 0o644 << 16
            zf.writestr(info, files[name], zipfile.ZIP_DEFLATED)
    os.replace(part, out_path)
    return out_path


def _compiler() -> str:
    return os.environ.get("CC", "gcc")


def _compile(sources: pathlib.Path, lib: pathlib.Path):
    cmd = [_compiler(), *_CFLAGS, f"-I{sources}", f"-I{_FMI_HEADERS}",
           "-o", str(lib), str(sources / "fmi2_wrapper.c"), "-lm"]
    try:
        result = subprocess.run(cmd, check=False, capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise RuntimeError(f"C compiler not found: {cmd[0]}") from exc
    if result.returncode != 0:
        raise RuntimeError(f"compiling the FMU failed ({' '.join(cmd)}):\n{result.stderr}")
