"""FMU emitter: the controller as an FMI 2.0 co-simulation unit, as {path inside the FMU: text}.

`emit_controller_fmu` returns the FMU's text members: `modelDescription.xml`
and `sources/` (the generated C of the law in double precision, and the FMI
wrapper from templates/fmu_controller.c.j2).  Compiling the binary and
zipping are the build's job (synth.build.package_fmu).  The variables:

- parameters (model parameters and gains), causality "parameter",
  variability "tunable", start = the model file's value, with unit;
- inputs: the states `x.<name>`, references `ref.<output>` (order 0) and
  `ref.<output>.d<k>`, disturbances `dist.<name>` and `dist.<name>.d<k>`, in
  the order of the C arrays;
- outputs: the inputs of the plant `u.<name>` and the status bitmask
  `status` (Integer), direct feedthrough from every input.

`fmu_variables` gives the same list for the manifest, each with the C array
and slot it maps to.  The GUID is a hash of the model description's content
and the sources, so the same model always gives the same FMU.

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> law = derive_law(analyze(load_model("tests/models/pendulum.yaml")))
    >>> sorted(emit_controller_fmu(law))
    ['modelDescription.xml', 'sources/fmu_wrapper.c', 'sources/pendulum.c', 'sources/pendulum.h']
    >>> [v["name"] for v in fmu_variables(law) if v["causality"] == "output"]
    ['u.tau', 'status']
"""
from __future__ import annotations

import hashlib
from xml.sax.saxutils import escape

from synth.emit.interface_units import interface_units
from synth.model.quantities import QuantityUnits
from synth import __version__
from synth.emit.c.code import emit_c
from synth.symbolic.interface import Interface
from synth.emit.c.printer import c_name
from synth.emit.templating import render
from synth.symbolic.law import ControlLaw


def controller_identifier(law: ControlLaw) -> str:
    """The FMU's modelIdentifier (a C identifier: also the binary's file name)."""
    return f"{law.model.name}_controller"


def fmu_variables(law: ControlLaw) -> list[dict]:
    """Every FMU variable: name, value reference, causality, type and the C slot it maps to."""
    m = law.model
    iface = Interface.of(law)
    units = interface_units(law)
    descriptions = {v.name: v.description for v in m.states + m.inputs + m.disturbances + m.parameters}
    out: list[dict] = []
    physical = {p.name for p in m.parameters}
    corners = law.schedule_corner
    for k, (field, value, role, output, order) in enumerate(iface.params):
        out.append({"name": field, "causality": "parameter", "variability": "tunable", "type": "Real",
                    "array": "p", "index": k, "field": c_name(field), "start": value,
                    "unit": units.fields[field] or None, "physical": field in physical,
                    "description": descriptions.get(field) or (f"gain c{order} of output {output}"
                                                               if role == "gain" else
                                                               f"gain c{order} of output {output} in _step"
                                                               if role == "step_gain" else
                                                               f"gain c{order} of output {output} in _step at the "
                                                               f"schedule's corner {corners[field]}"
                                                               if role == "scheduled_gain" else None)})
    for k, name in enumerate(iface.states):
        out.append({"name": f"x.{name}", "causality": "input", "array": "x", "index": k,
                    "unit": units.x[k] or None, "description": descriptions.get(name)})
    for k, (signal, order) in enumerate(iface.ref):
        out.append({"name": f"ref.{signal}" + (f".d{order}" if order else ""), "causality": "input",
                    "array": "ref", "index": k, "unit": units.ref[k] or None,
                    "description": f"reference of {signal}" + (f", derivative {order}" if order else "")})
    for k, (signal, order) in enumerate(iface.dist):
        out.append({"name": f"dist.{signal}" + (f".d{order}" if order else ""), "causality": "input",
                    "array": "dist", "index": k, "unit": units.dist[k] or None,
                    "description": f"disturbance {signal}" + (f", derivative {order}" if order else "")})
    for k, (name, _, _) in enumerate(iface.inputs):
        out.append({"name": f"u.{name}", "causality": "output", "array": "u", "index": k,
                    "unit": units.u[k] or None, "description": descriptions.get(name)})
    return _numbered(out, "the law's status bitmask (see the C header)")


def _numbered(reals: list[dict], status: str) -> list[dict]:
    """The Real variables with value references 0, 1, ... (inputs start at 0), then the Integer
    `status` output (its own value reference 0)."""
    out = []
    for vr, v in enumerate(reals):
        v = dict(v, vr=vr)
        v.setdefault("type", "Real")
        v.setdefault("variability", "continuous")
        if v["causality"] == "input":
            v["start"] = 0.0
        out.append(v)
    out.append({"name": "status", "causality": "output", "array": "status", "index": 0, "vr": 0,
                "type": "Integer", "variability": "discrete", "unit": None, "description": status})
    return out


def manifest_entry(file: str, variables: list[dict]) -> dict:
    """The manifest's description of one FMU: its file and each variable's C slot."""
    return {"file": file, "fmi_version": "2.0",
            "variables": [{"name": v["name"], "causality": v["causality"], "array": v["array"],
                           "index": v["index"], "value_reference": v["vr"], "type": v["type"]} for v in variables]}


def _number(value: float) -> str:
    return repr(float(value))


def emit_controller_fmu(law: ControlLaw) -> dict[str, str]:
    """The text members of `<name>_controller.fmu` (FMI 2.0 co-simulation)."""
    m = law.model
    iface = Interface.of(law)
    lvalue = {"p": lambda v: f"s->p.{v['field']}", "x": lambda v: f"s->x[{v['index']}]",
              "ref": lambda v: f"s->ref[{v['index']}]", "dist": lambda v: f"s->dist[{v['index']}]",
              "u": lambda v: f"s->u[{v['index']}]"}
    scenario_steps = [s.sample_time for s in m.scenarios]
    step = (m.controller.sample_time if m.controller and m.controller.sample_time else
            scenario_steps[0] if scenario_steps else 1e-3)

    def context(reals):
        starts = [{"lvalue": v["lvalue"].replace("s->", "c->"), "start": _number(v["start"])}
                  for v in reals if v["causality"] == "input" and v["start"] != 0.0]
        return dict(nx=len(iface.states), nref=max(len(iface.ref), 1), ndist=max(len(iface.dist), 1),
                    nu=len(iface.inputs), starts=starts)
    return _emit_wrapped(law, controller_identifier(law), fmu_variables(law), lvalue, "fmu/fmu_controller.c.j2",
                         m.description or f"synth controller of {m.name}", step, context)


def _emit_wrapped(law: ControlLaw, ident: str, variables: list[dict], lvalue: dict, template: str,
                  description_text: str, step: float, context) -> dict[str, str]:
    """The members of an FMU around the model's generated C: model description (GUID from its content and
    the sources), the wrapper rendered from `template` with the variables' C lvalues, the C itself.
    `context(reals)` gives the wrapper's own template variables."""
    m = law.model
    c_files = emit_c(law, "double")
    reals = [dict(v, lvalue=lvalue[v["array"]](v), physical=v.get("physical", False))
             for v in variables if v["type"] == "Real"]
    settable = [v for v in reals if v["causality"] in ("parameter", "input")]
    inputs = [k + 1 for k, v in enumerate(variables) if v["causality"] == "input"]
    outputs = [k + 1 for k, v in enumerate(variables) if v["causality"] == "output"]
    sources = sorted([f"{m.name}.c", "fmu_wrapper.c"])
    described = _described(variables)
    units = unit_definitions(variables)

    # the GUID covers everything but itself: model description with a placeholder, and the sources
    def description(guid: str) -> str:
        return render("fmu/fmu_model_description.xml.j2", model_name=escape(m.name), guid=guid,
                      description=escape(description_text, {'"': "&quot;"}),
                      version=__version__, id=ident, sources=sources, units=units, stop=None, interpolate="false",
                      step=_number(step), variables=described, outputs=outputs,
                      dependencies=" ".join(str(i) for i in inputs))
    guid = _guid(description(""), [c_files[rel] for rel in sorted(c_files)])
    wrapper = render(template, guid=guid, name=m.name, id=ident, reals=reals, settable=settable, status_vr=0,
                     **context(reals))
    files = {"modelDescription.xml": description(guid), "sources/fmu_wrapper.c": wrapper}
    files.update({f"sources/{rel}": text for rel, text in c_files.items()})
    return dict(sorted(files.items()))


def firmware_identifier(law: ControlLaw) -> str:
    """The modelIdentifier of the FMU around `<name>_step` (a model with measurements only)."""
    return f"{law.model.name}_firmware"


def firmware_fmu_variables(law: ControlLaw) -> list[dict]:
    """The firmware FMU's variables: parameters (with the estimator's tuning), the measurements
    `meas.<name>` and the step's reference inputs as inputs; u, the estimates the law was fed
    (`est.<state>`, `est.<disturbance>[.d<k>]`, `est.<parameter>` of the parameters estimated
    online) and the status as outputs."""
    from synth.symbolic.estimator import estimator_of
    m = law.model
    design = estimator_of(law)
    tuning = {f for f, _, _ in design.parameters()}
    law_vars = fmu_variables(law)

    def of(array):
        return [v for v in law_vars if v["array"] == array]
    # the estimator's tuning feeds params_update (the filters' sampled coefficients) like a physical one
    out = [dict(v, physical=v.get("physical") or v["name"] in tuning) for v in of("p")]
    meas_units = interface_units(law).meas
    out += [{"name": f"meas.{mm.name}", "causality": "input", "array": "meas", "index": k,
             "unit": meas_units[k] or None, "description": mm.description or f"measurement {mm.name}"}
            for k, mm in enumerate(design.measurements)]
    if design.reference_filters:
        out += [{"name": f"ref.{rf.output}", "causality": "input", "array": "ref", "index": k,
                 "unit": QuantityUnits(m).of(rf.output) or None,
                 "description": f"raw setpoint of {rf.output} (filtered by the FMU)"}
                for k, rf in enumerate(design.reference_filters)]
    else:
        out += of("ref")
    out += of("u")
    # the estimates: the law's x[] and dist[] as the step fed them (outputs, so without a start value)
    def estimate(v, name, array, description):
        return {**{k: w for k, w in v.items() if k != "start"}, "name": f"est.{name}", "causality": "output",
                "array": array, "description": f"{description} as the law got it"}
    out += [estimate(v, v["name"][2:], "est_x", v["name"][2:]) for v in of("x")]
    out += [estimate(v, v["name"][5:], "est_dist", v["description"]) for v in of("dist")]
    q = QuantityUnits(m)
    out += [{"name": f"est.{name}", "causality": "output", "array": "est_z", "index": i, "unit": q.of(name) or None,
             "description": f"the estimate of the parameter {name} the law got"}
            for name, i, _, _ in design.parameters_estimated]
    return _numbered(out, "the step's status bitmask (see the C header)")


def emit_firmware_fmu(law: ControlLaw) -> dict[str, str]:
    """The text members of `<name>_firmware.fmu`: `<name>_step` as an FMI 2.0 co-simulation unit.

    Sampled, as on the controller board: at a communication point, reading u (or an estimate,
    or the status) runs one `<name>_step` on the measurements set there, from the state of the
    last communication point (so reading twice never steps twice); fmi2DoStep keeps that state
    and holds u over the step. The first evaluation initializes the state from the measurements.
    """
    from synth.symbolic.estimator import estimator_of
    m = law.model
    design = estimator_of(law)
    lvalue = {"p": lambda v: f"s->p.{v['field']}", "meas": lambda v: f"s->meas[{v['index']}]",
              "ref": lambda v: f"s->ref[{v['index']}]", "u": lambda v: f"s->u[{v['index']}]",
              "est_x": lambda v: f"s->next.x[{v['index']}]", "est_dist": lambda v: f"s->next.dist[{v['index']}]",
              "est_z": lambda v: f"s->next.z[{v['index']}]"}
    nref = len(design.reference_filters) or len(law.references)
    return _emit_wrapped(law, firmware_identifier(law), firmware_fmu_variables(law), lvalue, "fmu/fmu_firmware.c.j2",
                         f"synth firmware of {m.name}: estimator, law and compensation", design.sample_time,
                         lambda reals: dict(nm=len(design.measurements), nref=nref, nu=len(m.inputs)))


#: disturbance derivatives the plant FMU takes through fmi2SetRealInputDerivatives
PLANT_INPUT_ORDER = 5
#: RK4 steps per communication step, as `synth simulate` takes per sample
PLANT_SUBSTEPS = 40


def plant_identifier(model) -> str:
    return f"{model.name}_plant"


def plant_fmu_variables(model) -> list[dict]:
    """The plant FMU's variables: parameters, initial states, inputs u and d, outputs x and y."""
    first = model.scenarios[0].initial_state if model.scenarios else {}
    q = QuantityUnits(model)
    out: list[dict] = []
    for k, p in enumerate(model.parameters):
        out.append({"name": p.name, "causality": "parameter", "variability": "tunable", "array": "p", "index": k,
                    "start": p.value, "unit": q.of(p.name) or None, "description": p.description})
    for k, s in enumerate(model.states):
        out.append({"name": f"x0.{s.name}", "causality": "parameter", "variability": "fixed", "array": "x0",
                    "index": k, "start": first.get(s.name, 0.0), "unit": q.of(s.name) or None,
                    "description": f"initial value of {s.name}"})
    for k, u in enumerate(model.inputs):
        out.append({"name": f"u.{u.name}", "causality": "input", "array": "u", "index": k, "start": 0.0,
                    "unit": q.of(u.name) or None, "description": u.description})
    for k, d in enumerate(model.disturbances):
        out.append({"name": f"d.{d.name}", "causality": "input", "array": "d", "index": k, "start": 0.0,
                    "unit": q.of(d.name) or None, "description": d.description})
    for k, s in enumerate(model.states):
        out.append({"name": f"x.{s.name}", "causality": "output", "array": "x", "index": k,
                    "unit": q.of(s.name) or None, "description": s.description})
    for k, o in enumerate(model.outputs):
        out.append({"name": f"y.{o.name}", "causality": "output", "array": "y", "index": k,
                    "unit": q.of(o.name) or None, "description": f"output {o.name}"})
    for vr, v in enumerate(out):
        v["vr"] = vr
        v["type"] = "Real"
        v.setdefault("variability", "continuous")
    out.append({"name": "substeps", "causality": "parameter", "variability": "fixed", "array": "substeps",
                "index": 0, "vr": 0, "type": "Integer", "start": PLANT_SUBSTEPS, "unit": None,
                "description": "RK4 steps per communication step"})
    return out


def emit_plant_fmu(model) -> dict[str, str]:
    """The text members of `<name>_plant.fmu`: the model with synth simulate's fixed-step RK4."""
    from synth.emit.c.statements import Scope
    from synth.emit.c.printer import CPrinter, real_literal, used_guards
    from synth.emit.plant.code import emit_plant
    from synth.errors import BuildError
    for u in model.inputs:
        if u.delay is not None and u.delay.value > 0:
            raise BuildError(f"the plant FMU cannot delay {u.name} by {u.delay.value} samples (an FMU does not know the "
                             "importer's sample time): declare the delay's value 0 (its range still counts for the "
                             "design), or build without --fmu-plant", **model.where(f"inputs.{u.name}.delay"))
    ident = plant_identifier(model)
    variables = plant_fmu_variables(model)
    lvalue = {"p": "s->p[{}]", "x0": "s->x0[{}]", "u": "s->u[{}]", "d": "s->d[{}][0]", "x": "s->x[{}]",
              "y": "y[{}]"}
    reals = [dict(v, lvalue=lvalue[v["array"]].format(v["index"])) for v in variables if v["type"] == "Real"]
    settable = [v for v in reals if v["causality"] in ("parameter", "input")]
    names = {p.sym: c_name(p.name) for p in model.parameters}
    names.update({s.sym: c_name(s.name) for s in model.states})
    names.update({d.sym: c_name(d.name) for d in model.definitions})
    scope = Scope(CPrinter(names, "double"), "double", indent=1)
    used = set().union(*(o.expr.free_symbols for o in model.outputs))
    for d in reversed(model.definitions):
        if d.sym in used:
            used |= d.expr.free_symbols
    for k, p in enumerate(model.parameters):
        if p.sym in used:
            scope.line(f"const double {names[p.sym]} = p[{k}];")
    for k, st in enumerate(model.states):
        if st.sym in used:
            scope.line(f"const double {names[st.sym]} = x[{k}];")
    scope.define([(d.sym, d.expr) for d in model.definitions if d.sym in used])
    scope.assign([(f"y[{k}]", o.expr) for k, o in enumerate(model.outputs)], [False] * len(model.outputs))
    scope.line("(void)p;")
    scope.line("(void)x;")
    lit = lambda v: real_literal(float(v), "double")  # noqa: E731
    outputs = [k + 1 for k, v in enumerate(variables) if v["causality"] == "output"]
    sources = sorted(["plant.c", "fmu_wrapper.c"])
    described = _described(variables)
    units = unit_definitions(variables)
    steps = [s.sample_time for s in model.scenarios]
    plant_c = emit_plant(model)   # the model as written: no scenario's limits

    def description(guid: str) -> str:
        return render("fmu/fmu_model_description.xml.j2", model_name=escape(model.name), guid=guid,
                      description=escape(f"plant model of {model.name} (synth)", {'"': "&quot;"}),
                      version=__version__, id=ident, sources=sources, units=units, stop=None,
                      interpolate="true", step=_number(steps[0] if steps else 1e-3), variables=described,
                      outputs=outputs, dependencies="")
    guid = _guid(description(""), [plant_c])
    context = dict(name=model.name, id=ident, guid=guid, nx=len(model.states), nu=len(model.inputs),
                   lag_taus=", ".join(_number(u.lag.value if u.lag is not None else 0.0) for u in model.inputs),
                   nd=max(len(model.disturbances), 1), np=max(len(model.parameters), 1),
                   ny=len(model.outputs), max_order=PLANT_INPUT_ORDER, substeps=PLANT_SUBSTEPS,
                   p_default=", ".join(lit(p.value) for p in model.parameters) or "0.0",
                   x0_default=", ".join(lit(v["start"]) for v in variables if v["array"] == "x0"),
                   outputs_body="\n".join(scope.lines), reals=reals, settable=settable,
                   guards=used_guards("\n".join(scope.lines)), real_t="double", zero="0.0", one="1.0", suffix="")
    return {"modelDescription.xml": description(guid), "sources/fmu_wrapper.c": render("fmu/fmu_plant.c.j2", **context),
            "sources/plant.c": plant_c}


def unit_definitions(variables: list[dict]) -> list[dict]:
    """FMI 2.0's UnitDefinitions of the units the variables use: each unit's SI base exponents
    (integers only: a unit with a fractional power, sqrt(Pa), is declared by name alone) and
    its factor to them."""
    from synth.model.units import BASE, UnitError, modelica_unit, parse_unit
    fmi = {"m": "m", "kg": "kg", "s": "s", "A": "A", "K": "K", "mol": "mol", "cd": "cd"}
    out = []
    written = {modelica_unit(v["unit"]): v["unit"] for v in variables if v.get("unit")}
    for spelled in sorted(written):
        name = written[spelled]
        try:
            u = parse_unit(name)
        except UnitError:
            u = None
        base = None
        if u is not None and all(e.denominator == 1 for e in u.dims):
            attrs = [f'{fmi[b]}="{int(e)}"' for b, e in zip(BASE, u.dims) if e]
            if u.scale != 1:
                attrs.append(f'factor="{_number(float(u.scale))}"')
            base = " ".join(attrs)
        spelled_xml = escape(spelled, {'"': "&quot;"})
        out.append({"name": spelled_xml, "base": base,
                    "xml": f'    <Unit name="{spelled_xml}"/>' if base is None else
                    f'    <Unit name="{spelled_xml}">\n      <BaseUnit {base}/>\n    </Unit>'})
    return out


def _described(variables: list[dict]) -> list[dict]:
    """Variables with the attributes of the model description, XML-escaped, units in Modelica's
    spelling (`m/s2`, `N.s/m`, `Ohm`: FMI's unit strings)."""
    from synth.model.units import modelica_unit
    out = []
    for v in variables:
        d = dict(v)
        d["start"] = None if d.get("start") is None else (str(d["start"]) if d["type"] == "Integer"
                                                          else _number(d["start"]))
        d["initial"] = "calculated" if d["causality"] == "output" else None
        d["description"] = escape(d["description"], {'"': "&quot;"}) if d.get("description") else None
        d["unit"] = escape(modelica_unit(d["unit"]), {'"': "&quot;"}) if d.get("unit") else None
        d["name"] = escape(d["name"])
        out.append(d)
    return out


def _guid(description: str, sources) -> str:
    """A GUID from the model description (without its GUID) and the sources."""
    digest = hashlib.sha256(description.encode())
    for text in sources:
        digest.update(text.encode())
    h = digest.hexdigest()
    return "{" + f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"
