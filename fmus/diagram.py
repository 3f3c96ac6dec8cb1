"""A whole diagram of symbolic blocks and noise sources as an FMU model (closed loops too).

The fused CasADi expressions of the diagram (:class:`hrisim.core.system.System`) become the
FMU's ``ode``, ``output`` and discrete ``update`` functions of ``(t, x, z, u, p, e)``; ``t``
is the diagram time, from 0 at the start of the FMU run (whatever the start time of the
importer), so a diagram that depends on time (``Step``, ``Sine``) needs no extra state:

* **States**: every continuous state, named ``block.x[1..n]``, or after the block's own
  ``state_names()`` with 1-based indices (``robot.q[1]``, ``robot.qdot[1]``); a diagram
  without one has none.
* **Discrete states** of sampled blocks (``monitor.z[1..n]``), updated at the diagram's
  instants, and the **noise** of table sources, carried as tables drawn at export for the
  horizon ``stop_time`` (:mod:`.diagram_sampled`).
* **Inputs**: the diagram's exported input ports (``ports: inputs:``), or the input ports
  given as ``block.port``.  Each input is *added* to what drives its port: a wired port gets
  ``signal + input``, an unconnected port ``default + input`` (an additive perturbation,
  like the analysis points of :func:`hrisim.core.linearize.linearize`); start value 0, so
  the FMU at rest reproduces the diagram.  An exported input that fans out to several
  block inputs drives them all.  FMI names: ``<exported name>[i]`` or ``block.port[i]``.
* **Outputs**: the exported output ports (``ports: outputs:``), the output ports given as
  ``block.port``, or else the diagram's ``log`` signals; named like the inputs.  An output
  equal to a state is exposed as that state variable (``robot.q[1]``).
* **Parameters**: every tunable parameter of every block (``block.param``, or
  ``block.param[i]`` for vectors and ``block.param[i,j]`` for matrices, 1-based), start
  values from the diagram with its variant and overrides.  Disabled blocks stay disabled
  (their outputs and state derivatives are zero).

A robot plant is exported as its one-block diagram (:mod:`.plant`) with a
:class:`~.names.Naming` that leaves the block's name out of the states and parameters
(``q[1]``, ``friction``) and names the robot parameters as the model does (``l1``).

Units and descriptions come from the ports and parameters (:mod:`hrisim.fmus.meaning`); a
state has those of the block output that equals it (``robot.q``).  The default experiment is
the diagram's ``solver`` section: start 0, stop ``t_end``, tolerance ``rtol`` and step
``step``, which is also the default internal step ``cs_step``.

Indices are 1-based in all FMI names (hrisim's own signal selections are 0-based).  Diagrams
with opaque blocks (FMUs, Python functions) are refused, as are events that change
parameters; ``stop`` events are run settings and are not part of the model.  Jumps of time
sources (a ``Step``) are not announced as FMI time events: a co-simulation step or an
integrator of the importer has to resolve them.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from hrisim.core.errors import did_you_mean
from hrisim.core.loader import inner_output, input_ends
from hrisim.core.system import System
from hrisim.core.wiring import Endpoint, parse_signal

from .diagram_sampled import sampled_part
from .meaning import element_units, parameter_details, port_description, port_unit
from .names import Naming, diagram_z_names, element_names
from .spec import Experiment, FmuModelSpec


def _refuse_unsupported(diagram, system: System) -> None:
    if system.opaque:
        block = diagram.blocks[system.opaque[0]]
        raise ValueError(
            f"cannot export the diagram as an FMU: block '{block.name}' ({block.type_name}) "
            "is evaluated outside CasADi (an FMU or Python function); only diagrams of "
            "symbolic blocks and table sources can be exported")
    for event in diagram.events:
        action = event.get("action", "stop") if isinstance(event, dict) else "stop"
        if action != "stop":
            name = event.get("name", event.get("signal"))
            raise ValueError(f"cannot export the diagram as an FMU: event '{name}' changes "
                             "parameters during the run")


def _block_inputs(diagram, ends: list[Endpoint], label: str) -> list[tuple[str, str]]:
    ports = []
    for end in ends:
        block = diagram.blocks.get(end.block)
        if block is None or end.port not in block.d.inputs:
            names = [f"{b}.{p}" for b, blk in diagram.blocks.items() for p in blk.d.inputs]
            raise ValueError(f"FMU input {label}: '{end.block}.{end.port}' is not an input "
                             f"port of a block; {did_you_mean(f'{end.block}.{end.port}', names)}")
        ports.append((end.block, end.port))
    return ports


def _inputs(diagram, inputs) -> list[tuple[str, list[tuple[str, str]]]]:
    """``(FMI base name, block input ports)`` of every FMU input."""
    if inputs is None:
        exported = (diagram.loaded.data.get("ports") or {}).get("inputs") or {}
        return [(str(name), _block_inputs(
            diagram, input_ends(diagram.loaded, Endpoint("", str(name))), f"'{name}'"))
                for name in exported]
    out = []
    for text in inputs:
        end = parse_signal(text)
        if end.index is not None:
            raise ValueError(f"FMU input '{text}': give a whole input port, without an index")
        out.append((f"{end.block}.{end.port}",
                    _block_inputs(diagram, input_ends(diagram.loaded, end), f"'{text}'")))
    return out


def _outputs(diagram, outputs) -> list[tuple[str, tuple[str, str], list[int]]]:
    """``(FMI base name, (block, port), element indices)`` of every FMU output."""
    if outputs is None:
        exported = (diagram.loaded.data.get("ports") or {}).get("outputs") or {}
        if exported:
            out = []
            for name in exported:
                end = inner_output(diagram.loaded, diagram.loaded.exports_out[str(name)])
                try:
                    key = diagram.resolve_signal(f"{end.block}.{end.port}")
                except KeyError as exc:
                    raise ValueError(f"FMU output '{name}': {exc.args[0]}") from None
                out.append((str(name), key, list(range(diagram.blocks[key[0]].out_size[key[1]]))))
            return out
        outputs = diagram.log
    out = []
    for text in outputs:
        end = parse_signal(text)
        try:
            key = diagram.resolve_signal(f"{end.block}.{end.port}")
        except KeyError as exc:
            raise ValueError(f"FMU output '{text}': {exc.args[0]}") from None
        out.append((f"{end.block}.{end.port}", key,
                    end.indices(diagram.blocks[key[0]].out_size[key[1]])))
    return out


def diagram_fmu_spec(diagram, inputs=None, outputs=None, cs_step: float | None = None,
                     model_name: str | None = None, stop_time: float | None = None,
                     naming: Naming | None = None) -> FmuModelSpec:
    """The FMU model of a loaded diagram of symbolic blocks and table sources.

    Parameters
    ----------
    diagram : hrisim.core.diagram.Diagram
        The loaded diagram (its variant and overrides give the start values).
    inputs : list of str, optional
        Input ports ``block.port`` (or exported subsystem inputs ``sub.port``) that become
        additive FMU inputs; default: the diagram's exported inputs (``ports: inputs:``).
    outputs : list of str, optional
        Output ports ``block.port`` (an index selects elements, 0-based as in hrisim);
        default: the exported outputs (``ports: outputs:``), else the ``log`` signals.
    cs_step : float, optional
        Internal RK4 step of the co-simulation interface (s); default: the solver's
        ``step``.
    model_name : str, optional
        Default: the diagram file's name, with the variant (``joint_pd_tuned``).
    stop_time : float, optional
        Stop time of the default experiment (s) and horizon of the noise tables; default:
        the solver's ``t_end``.  The default experiment starts at 0 with the solver's
        ``rtol`` and ``step``.
    naming : Naming, optional
        How states and parameters are named; default: after their blocks (``robot.q[1]``).

    Returns
    -------
    FmuModelSpec
        See the module documentation for the variables.

    Raises
    ------
    ValueError
        If a block is opaque (the message names it), an event changes parameters, or an
        input or output does not name a port.
    """
    naming = naming or Naming()
    _refuse_unsupported(diagram, diagram.system)
    fmu_inputs = _inputs(diagram, inputs)
    fmu_outputs = _outputs(diagram, outputs)
    perturbed = [port for _, ports in fmu_inputs for port in ports]
    repeated = sorted({f"{b}.{p}" for b, p in perturbed if perturbed.count((b, p)) > 1})
    if repeated:
        raise ValueError(f"input port(s) {repeated} are driven by more than one FMU input")
    unfed = [f"{b}.{p}" for b, p in diagram.graph.open if (b, p) not in perturbed]
    if unfed:
        raise ValueError(f"{diagram.path}: input port(s) {unfed} are not driven: they are "
                         "exported inputs of the diagram, but not inputs of the FMU; export "
                         "them with --input, or connect something to them")

    system = System(diagram.graph, diagram.loaded.places, tuple(perturbed))
    t, X, Z, P, E = system.symbols
    units, texts = {}, {}
    where = naming.qualified
    u_names, u, w = _input_symbols(diagram, system, fmu_inputs, units, texts, where)
    y_names, y_sym = _output_symbols(diagram, system, fmu_outputs, units, texts, where)
    p_names, p_index, p, p_full = _parameter_symbols(
        diagram, system, set(u_names + y_names + diagram_z_names(system)), naming, units,
        texts)
    x = ca.SX.sym("x", system.x.size)

    horizon = diagram.settings.t_end if stop_time is None else stop_time
    step = diagram.settings.step if cs_step is None else cs_step
    part, e_full, e = sampled_part(diagram, system, horizon, step)
    z = ca.SX.sym("z", system.z.size)
    t_fmu = ca.SX.sym("t")
    args = [t, X, Z, P, E] + ([system.W] if system.w.size else [])
    values = [t_fmu, x, z, p_full, e_full] + ([w] if system.w.size else [])
    fused = ca.Function("fused", args, [system.XDOT, y_sym, system.ZNEXT])
    xdot, y, znext = fused(*values)

    x_names = naming.states(diagram, system, dict(zip(y_names, ca.vertsplit(y))), x)
    _describe_states(diagram, system, ca.Function("signals", args, list(system.signals.values())),
                     values, (x, x_names, z, p, p_names, p_index), units, texts, where)
    fmu_args = [t_fmu, x, z, u, p, e]
    ode = ca.Function("ode", fmu_args, [xdot])
    out = ca.Function("out", fmu_args, [y])
    sampled = part(ca.Function("upd", fmu_args, [znext])) if part else None
    stem = diagram.path.stem + (f"_{diagram.variant}" if diagram.variant else "")
    description = diagram.description.splitlines()[0] if diagram.description else \
        f"Diagram {diagram.path.name}"
    solver, values = diagram.settings, diagram.context()  # the export's x and p lay out alike
    experiment = Experiment(0.0, horizon, solver.rtol, solver.step)
    return FmuModelSpec(
        model_name=model_name or stem, description=description, ode=ode, output=out,
        state_names=x_names, x0=values.x0(), input_names=u_names, u0=np.zeros(len(u_names)),
        output_names=y_names, parameter_names=p_names, p0=_largest_for_open(values.p[p_index]),
        units=units, descriptions=texts, cs_step=step, experiment=experiment, sampled=sampled)


def _largest_for_open(p: np.ndarray) -> np.ndarray:
    """The parameters' start values with an open limit (+-inf, which only a parameter that
    allows it holds, as a saturation's) as +-the largest double: it clips no finite value,
    and FMI start values and C literals are finite."""
    biggest = np.finfo(float).max
    return np.nan_to_num(p, nan=np.nan, posinf=biggest, neginf=-biggest)


def _input_symbols(diagram, system: System, fmu_inputs, units: dict, texts: dict,
                   where: bool):
    """The FMU inputs ``u`` and what they add to the perturbed ports, ``w = M u``.

    One FMU input per input, repeated for fanned-out ports.  Returns ``(names, u, w)``;
    fills ``units`` and ``texts`` (which say where the ports are if ``where``).
    """
    u_names, sizes = [], []
    for name, ports in fmu_inputs:
        port_sizes = {diagram.blocks[b].in_size[q] for b, q in ports}
        if len(port_sizes) != 1:
            raise ValueError(f"FMU input '{name}' drives ports of different sizes: "
                             f"{[f'{b}.{q}' for b, q in ports]}")
        size = port_sizes.pop()
        sizes.append(size)
        u_names += element_names(name, size)
        port_units = {port_unit(diagram, b, q, "inputs") for b, q in ports}
        if len(port_units) == 1 and (unit := port_units.pop()):
            units.update(dict.fromkeys(u_names[-size:], unit))
        b, q = ports[0]
        text = port_description(diagram, b, q, "inputs", where)
        if where:
            text += f", added to what drives {', '.join(f'{b}.{q}' for b, q in ports)}"
        texts.update(dict.fromkeys(u_names[-size:], text))
    u = ca.SX.sym("u", len(u_names))
    w = ca.SX.zeros(system.w.size)
    start = 0
    for (_, ports), size in zip(fmu_inputs, sizes):
        for key in ports:
            w[system.w.slots[key].slice] = u[start:start + size]
        start += size
    return u_names, u, w


def _output_symbols(diagram, system: System, fmu_outputs, units: dict, texts: dict,
                    where: bool):
    """The names and expressions of the FMU outputs; fills ``units`` and ``texts``."""
    y_parts, y_names = [], []
    for name, key, indices in fmu_outputs:
        signal = system.signals[key]
        y_parts += [signal[i] for i in indices]
        size = diagram.blocks[key[0]].out_size[key[1]]
        names = element_names(name, size)
        y_names += [names[i] for i in indices]
        port_units = element_units(diagram, *key, "outputs")
        units.update({names[i]: port_units[i] for i in indices if port_units[i]})
        texts.update(dict.fromkeys(y_names[-len(indices):],
                                   port_description(diagram, *key, "outputs", where)))
    y_sym = ca.vertcat(*y_parts) if y_parts else ca.SX(0, 1)
    return y_names, y_sym


def _parameter_symbols(diagram, system: System, taken: set[str], naming: Naming,
                       units: dict, texts: dict):
    """The FMU parameters: the tunable entries of the system's ``p`` (the enable flags are
    fixed at their values), named by ``naming``; the elements of one parameter that it gives
    one name are one FMU parameter.  Returns ``(names, indices in p, symbols, p of the
    system)``; fills ``units`` and ``texts``.  A name in ``taken`` is changed
    (:meth:`Naming.unclash`).

    Raises
    ------
    ValueError
        If elements given one name have different values.
    """
    p_names, p_index, of_element = [], [], {}
    start = diagram.context().p
    for (block, key), slot in system.p.slots.items():
        if key == "__enabled__":
            continue
        b = diagram.blocks[block]
        names = [naming.unclash(block, n, taken) for n in naming.parameter(b, key,
                                                                            b.tunables()[key])]
        details = parameter_details(b, key, slot.size, naming.qualified)
        first = {}  # name -> its index in p_names
        for i, name, (unit, text) in zip(range(slot.start, slot.start + slot.size), names,
                                         details):
            if name not in first:
                first[name] = len(p_names)
                p_names.append(name)
                p_index.append(i)
                texts[name] = text
                if unit:
                    units[name] = unit
            elif start[i] != start[p_index[first[name]]]:
                raise ValueError(f"{block}.{key}: the elements named {name} differ")
            of_element[i] = first[name]
    p = ca.SX.sym("p", len(p_names))
    p_full = ca.SX(ca.DM(start))
    for i, k in of_element.items():
        p_full[i] = p[k]
    return p_names, p_index, p, p_full


def _describe_states(diagram, system: System, signals: ca.Function, values, symbols,
                     units: dict, texts: dict, where: bool) -> None:
    """Units and descriptions of the states, discrete states and parameters.

    ``symbols`` is ``(x, x_names, z, p, p_names, p_index)``; ``signals(*values)`` are the
    system's signals in the FMU's symbols (see :func:`_meaning_from_outputs`).
    """
    x, x_names, z, p, p_names, p_index = symbols
    states = {x[slot.start + i].name(): (block, x_names[slot.start + i])
              for block, slot in system.x.slots.items() for i in range(slot.size)}
    z_names = diagram_z_names(system)
    states.update({z[slot.start + i].name(): (block, z_names[slot.start + i])
                   for block, slot in system.z.slots.items() for i in range(slot.size)})
    owner = {i: block for (block, _), slot in system.p.slots.items()
             for i in range(slot.start, slot.start + slot.size)}
    parameters = {p[k].name(): (owner[i], name) for k, (i, name) in enumerate(zip(p_index,
                                                                                   p_names))}
    _meaning_from_outputs(diagram, dict(zip(system.signals, signals.call(values))), states,
                          parameters, units, texts, where)
    for block, slot in system.x.slots.items():
        for i in range(slot.size):
            texts.setdefault(x_names[slot.start + i],
                             f"state {i + 1} of {diagram.blocks[block].type_name} {block}")
    for block, slot in system.z.slots.items():
        for i in range(slot.size):
            texts.setdefault(z_names[slot.start + i], f"discrete state {i + 1} of "
                             f"{diagram.blocks[block].type_name} {block}")


def _meaning_from_outputs(diagram, signals: dict, states: dict, parameters: dict, units,
                         texts, where: bool) -> None:
    """Units and descriptions of the states and parameters that a block outputs unchanged.

    ``states`` and ``parameters`` map the name of a state or parameter symbol to ``(block,
    FMI name)``.  A state gets the unit and description of its block's output that is the
    state (``robot.q`` for ``robot.q[1]``), a parameter without a unit the unit of its
    block's output that is the parameter (the ``value`` of a ``Constant``).
    """
    for (block, port), signal in signals.items():
        for k in range(signal.numel()):
            key = signal[k].name() if signal[k].is_symbolic() else ""
            for table, describe in ((states, True), (parameters, False)):
                owner, name = table.get(key, (None, None))
                if owner != block:
                    continue
                if describe:
                    texts.setdefault(name, port_description(diagram, block, port, "outputs",
                                                            where))
                unit = element_units(diagram, block, port, "outputs")[k]
                if unit:
                    units.setdefault(name, unit)
