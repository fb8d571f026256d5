"""What keeps `synth design` from finding poles, said with figures and the hint that fits.

When neither the given poles scaled, nor the pole families, nor the estimator's tunings keep the
critical (scenario, plant) pairs stable, the search's best candidate (the least worst rho on the
critical set) is taken apart on its worst pair, each test one evaluation of the sampled loop:

* the declared actuator lags at their least: stable there, the lag is what limits;
* each uncertain parameter of the worst plant back at its value: stable there, that parameter's
  range is what limits (a friction the law cancels, an inertia, a stiffness);
* the nominal plant itself unstable with every candidate: the sample time or the estimator.

Each finding comes with its figures (rho before and after, the lag, the range) and the hint that
is right for it; the estimator's tunings tried are listed where the worst pair runs on sensors.
"""
from __future__ import annotations

from synth.design.poles import poles_of, round_poles
from synth.model.numbers import poles_line
from synth.model.model import lag_name


def what_limits(search, before) -> str:
    """The message of a design that found no feasible start (`search`: the `_Search` after its stages;
    `before`: the worst declared case of the given poles)."""
    if not search.ranked:
        pairs = ", ".join(f"{name} on {_label(changes)}" for name, changes in search.critical)
        return (f"no poles keep the sampled loop stable on the critical declared plants ({pairs}; worst "
                f"{before.label}, rho {before.worst:.3f})")
    rho, z = search.ranked[0]
    fields = search._fields_of(z)
    poles = {name: round_poles(poles_of(v, r)) for (name, r), v in zip(search.outputs, search.split(z))}
    radii = search.runs.pair_radii(search.critical, dict(search.held, **fields))
    worst = max(range(len(radii)), key=lambda i: radii[i] / search.limits[search.critical[i][0]])
    scenario, plant = search.critical[worst]
    worst_rho = radii[worst]
    head = (f"no poles keep the sampled loop stable on every declared plant: the best found ({poles_line(poles)}"
            f"{_choices_text(search, z)}) leaves rho {worst_rho:.4f} (stable below "
            f"{search.limits[scenario]:.4f}) in scenario {scenario} on {_label(plant)}")
    findings = _findings(search, fields, scenario, plant, worst_rho)
    tried = ""
    if search.tried:
        tried = ("; the estimator's process noise scaled (" + ", ".join(
            f"x{t['states']:g} on the unmeasured states, x{t['measured']:g} on the measured ones, "
            f"x{t['disturbances']:g} on the disturbances: rho {r:.4f}"
            for t, r in search.tried) + ") did not make it stable")
    return head + tried + ("; " + "; ".join(findings) if findings else
                           "; neither the lag nor any parameter's range alone decides it: shorten the sample time, "
                           "or give the estimator a faster disturbance (less process noise slows it, more speeds it)")


def _findings(search, fields, scenario, plant, worst_rho) -> list[str]:
    """What changes the worst pair's verdict at the best candidate: the lags at their least, each
    uncertain parameter back at its value, the nominal plant."""
    limit = search.limits[scenario]
    held = dict(search.held, **fields)
    m = search.runs.law.model
    out = []
    lags = {lag_name(u.name): u.lag.min for u in m.inputs if u.lag is not None and plant.get(lag_name(u.name))}
    if lags:
        rho = search.runs.pair_radii([(scenario, dict(plant, **lags))], held)[0]
        if rho <= limit:
            shown = ", ".join(f"{k} = {plant[k] * 1e3:g} ms" for k in lags)
            out.append(f"the actuator's lag limits it: rho {worst_rho:.4f} at {shown}, {rho:.4f} without it; slower "
                       "poles do not help behind it (the family grid tried them): declare the lag to the estimator "
                       "(estimator.lags), give a faster actuator's range, or shorten the sample time")
    values = {p.name: p.value for p in m.parameters}
    for name, value in plant.items():
        if name in lags or name not in values:
            continue
        rho = search.runs.pair_radii([(scenario, {k: v for k, v in plant.items() if k != name})], held)[0]
        if rho <= limit:
            out.append(f"the range of {name} limits it: rho {worst_rho:.4f} at {name} = {value:g}, {rho:.4f} at its "
                       f"value {values[name]:g}; {_parameter_hint(m, name)}")
    nominal = search.runs.pair_radii([(scenario, {})], held)[0]
    if nominal > limit:
        out.append(f"the nominal plant is unstable too (rho {nominal:.4f}): neither a range nor the lag decides it; "
                   + ("the estimator's loop or " if any(sc.name == scenario and sc.sensors for sc in m.scenarios)
                      else "") + "the sample time limits it")
    return out


def _parameter_hint(model, name: str) -> str:
    """The hint for a parameter whose range limits the design."""
    est = model.estimator
    spec = model.controller.model
    hints = []
    if spec is None or name not in {n for n, _, _ in spec.choices}:
        hints.append(f"where {name} enters a friction or another steep characteristic the law cancels, smooth it in "
                     "the controller's model and let synth design choose how much (controller: model: parameters: "
                     "with min and max)")
    if est is None or name not in est.parameters:
        hints.append(f"estimate {name} online (estimator.parameters) where the scenarios excite it")
    hints.append(f"or narrow {name}'s declared range to what the machine has")
    return ", ".join(hints)


def _choices_text(search, z) -> str:
    chosen = search.chosen(z)
    return "; " + ", ".join(f"{k} = {v:.3g}" for k, v in chosen.items()) if chosen else ""


def _label(changes) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in changes.items()) or "the nominal plant"
