"""The unit of every slot of the generated interface: params fields, x[], u[], ref[], dist[], meas[], z[].

One table for every emitter that shows units (the C header's comments, the manifest, the report,
the FMUs' variables), from the model's checked units (`model.quantities.QuantityUnits`).  A slot
whose unit the model neither declares nor fixes is "".

Example:
    >>> from synth import analyze, derive_law, load_model
    >>> u = interface_units(derive_law(analyze(load_model("examples/hydraulic_cylinder.yaml"))))
    >>> u.fields["c0_y"], u.fields["q_F_d_1"], u.ref[3], u.dist[1], u.fields["T_s"]
    ('1/s^3', 'N/s^(3/2)', 'm/s^3', 'N/s', 's')
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from synth.model.quantities import QuantityUnits
from synth.symbolic.interface import Interface
from synth.symbolic.law import ControlLaw


@dataclass(frozen=True)
class InterfaceUnits:
    """Units by slot: `fields` by params field name, the arrays by index."""
    fields: Mapping[str, str]
    x: tuple[str, ...]
    u: tuple[str, ...]
    ref: tuple[str, ...]
    dist: tuple[str, ...]
    meas: tuple[str, ...] = ()
    z: tuple[str, ...] = ()
    time: str = "s"


def interface_units(law: ControlLaw) -> InterfaceUnits:
    from synth.symbolic.estimator import estimator_of
    m = law.model
    q = QuantityUnits(m)
    iface = Interface.of(law)
    degree = {o.name: o.relative_degree for o in law.analysis.outputs}
    fields = {p.name: q.of(p.name) for p in m.parameters}
    fields.update({str(g.sym): q.gain(g.order, degree[g.output]) for g in law.gains + law.step_gains
                   + tuple(g for corner in law.schedule_gains for g in corner)})
    fields.update({str(f.sym): q.of(f.state) for f in law.jump_fields})
    time = str(q.time) if q.checked else ""
    design = estimator_of(law)
    meas, z = (), ()
    if design is not None:
        rate = f"rad/{time}" if time else ""
        fields["T_s"] = time
        for (f, _), n in zip(design.process_noise, design.z_names):
            fields[f] = q.per_sqrt_time(*q.z(design, n))
        for (f, _), n in zip(design.initial_std, design.z_names):
            fields[f] = q.z_unit(design, n)
        for (f, _), mm in zip(design.meas_noise, design.measurements):
            fields[f] = q.measurement(mm.name)
        for fl in design.filters:
            fields[fl.corner] = rate
        for rf in design.reference_filters:
            fields[rf.corner] = rate
            fields.update({f: "1" if q.checked else "" for f, _ in rf.coefficients})
        for j, field, _, band_field, _ in design.overlaps:
            fields[field] = fields[band_field] = q.of(m.inputs[j].name)
        for (f, _), _mm in zip(design.gates, design.measurements):
            fields[f] = "1" if q.checked else ""
        for (f, _), _mm in zip(design.resets, design.measurements):
            fields[f] = time
        if design.parameter_hold:
            fields[design.parameter_hold[0]] = time
        for fb in design.fallbacks:
            fields[fb.after_field] = time
            if fb.rate_field:
                fields[fb.rate_field] = q.derivative(fb.name, 1)
        meas = tuple(q.measurement(mm.name) for mm in design.measurements)
        z = tuple(q.z_unit(design, n) for n in design.z_names) if design.kind == "ekf" else ()
    return InterfaceUnits(
        {f.field: fields.get(f.field, "") for f in iface.params},
        tuple(q.of(s) for s in iface.states), tuple(q.of(n) for n, *_ in iface.inputs),
        tuple(q.derivative(s, k) for s, k in iface.ref), tuple(q.derivative(s, k) for s, k in iface.dist),
        meas, z, time)
