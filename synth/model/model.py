"""The Model: a plant as frozen data, from YAML (see loader) or built in Python.

A `Model` holds ordered states, inputs, disturbances, outputs, parameters,
definitions and dynamics as SymPy expressions over real symbols, plus the
optional controller and scenario sections.  Every later stage reads it and
none changes it.  `Model.build` is the Python entry point for new plants and
runs the same checks as the YAML loader (except those about YAML syntax).

Example:
    >>> from synth.model.expressions import symbol
    >>> x, v, u = symbol("x"), symbol("v"), symbol("u")
    >>> m = Model.build("cart", states={"x": v, "v": u}, inputs=["u"],
    ...                 outputs={"y": x}, controller={"poles": {"y": [-2, -3]}})
    >>> [s.name for s in m.states], m.outputs[0].expr
    (['x', 'v'], x)
"""
from __future__ import annotations

import keyword
import math
import re
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import sympy

from synth.errors import ModelError
from synth.model.expressions import RESERVED, not_real_reason, number, symbol
from synth.model.schema import keys

_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Variable:
    """A state, input or disturbance: name, optional description, unit, bounds, nominal value.

    `min`/`max` are the physical range (input limits for inputs); `nominal` is a
    typical value.  Both steer where the analysis samples its numeric checks.
    """
    name: str
    description: str = ""
    unit: str = ""
    min: float | None = None
    max: float | None = None
    nominal: float | None = None
    #: inputs only: the valve overlap the firmware compensates (`<name>_step`) and the band
    #: around 0 inside which the compensation is linear (so it does not chatter)
    overlap: float = 0.0
    overlap_band: float = 0.0
    #: inputs only: the value the law gives while the decoupling matrix is singular (a start-up
    #: input that leaves the singular set); None: the fallback (0 clipped to the limits)
    on_singular: float | None = None
    #: inputs only: the actuator's first-order lag [s] the model does not write (a valve spool), as
    #: a range the design must hold on; None: the input acts at once
    lag: "DeclaredRange | None" = None
    #: inputs only: the command's transport delay in whole samples, as a range; None: none
    delay: "DeclaredRange | None" = None
    #: inputs only: what `<name>_step` commands while a sensor of a state the law uses has had no
    #: fused reading for longer than a time-out; None: the law's command always
    fallback: "InputFallback | None" = None

    @property
    def sym(self) -> sympy.Symbol:
        return symbol(self.name)


@dataclass(frozen=True)
class InputFallback:
    """An input's command while an estimate the law uses is in doubt: when a watched sensor (by
    default every sensor of a state as it is) has had no fused reading for `after` [s], `<name>_step`
    holds the last command (`hold`), gives 0 (`close`: a valve's centre), or lets the command move at
    most `rate` per second toward the law's (`rate`), and reports STATUS_TIMEOUT."""
    after: float
    then: str
    rate: float | None = None
    #: the measurements it watches (names); None: every measurement of a state as it is
    sensors: tuple[str, ...] | None = None


@dataclass(frozen=True)
class DeclaredRange:
    """An input's declared actuator lag [s] or delay [whole samples]: the plant `synth simulate`
    runs has `value` (a lag acts inside the sample, integrated per RK4 substep: `simulate.lag_gains`;
    a delay gives the command of that many samples ago), and the plants the sampled loop, the
    margins and `synth design` judge have anything in [min, max] (like a parameter's range)."""
    value: float
    min: float
    max: float

    @property
    def uncertain(self) -> bool:
        return self.min < self.max


@dataclass(frozen=True)
class Uncertain:
    """A quantity of the plant with a declared range: a parameter, or an input's lag or delay
    (named `<input>.lag`, `<input>.delay`, as plant changes and design records name them);
    `floor`: the least value it can physically have (0 for both; a margin's search stops there)."""
    name: str
    value: float
    min: float
    max: float
    floor: float | None = None
    #: whole numbers only (a delay in samples): no margin is searched between them
    discrete: bool = False


def lag_name(input_name: str) -> str:
    """The name an input's lag goes by among a plant's changes (`{"U.lag": 0.005}`)."""
    return f"{input_name}.lag"


def delay_name(input_name: str) -> str:
    """The name an input's delay goes by among a plant's changes (`{"U.delay": 1}`)."""
    return f"{input_name}.delay"


@dataclass(frozen=True)
class Measurement:
    """A sensor signal: name = expression of states and disturbances (definitions inlined).

    `noise` is the sensor's expected standard deviation in its unit (the estimator's
    measurement noise); None lets the estimator choose."""
    name: str
    expr: sympy.Expr
    unit: str = ""
    description: str = ""
    noise: float | None = None

    @property
    def sym(self) -> sympy.Symbol:
        return symbol(self.name)


@dataclass(frozen=True)
class EstimatorSpec:
    """The `estimator:` section: which design reconstructs what is not measured, and its tuning.

    `kind` is "ekf" (extended Kalman filter on the states and each disturbance as an
    integrator chain), "filters" (derivative filters on measured signals only) or "auto".
    `process_noise` maps a state or disturbance name to a standard deviation per sqrt(s)
    (for a disturbance: of its highest modelled derivative); `initial_std` the starting
    uncertainty; `filter_corner` the corner [rad/s] of the derivative filters.
    `parameters` names uncertain parameters (with a declared range) that the EKF estimates
    online as slowly varying states, projected onto their range; `jumps` says how `<name>_step`
    evaluates a definition of the law that jumps in an estimated state: "plain" (at the estimate
    itself, the default) or "expected" (its expectation under the estimate's variance).  `lags`
    maps an input to the time constant [s] of the first-order actuator lag (a valve's spool) the
    EKF models as a state of its own: the plant's equations see the lagged input, the lag's state
    follows the commanded one."""
    kind: str = "auto"
    process_noise: Mapping[str, float] = field(default_factory=dict)
    initial_std: Mapping[str, float] = field(default_factory=dict)
    substeps: int = 4
    filter_corner: float | None = None
    parameters: tuple[str, ...] = ()
    jumps: str = "plain"
    lags: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Sensor:
    """How a scenario's sensor differs from ideal: quantization, noise (seeded), delay, bias;
    `present: false` runs the scenario without that measurement (the estimator is rebuilt)."""
    measurement: str
    resolution: float = 0.0
    noise: float = 0.0
    delay: int = 0
    bias: float = 0.0
    present: bool = True


@dataclass(frozen=True)
class Parameter:
    """A named constant with its value (the default the generated code ships with).

    `min`/`max` declare the range the real plant may have (declared uncertainty): the
    robustness analysis varies the plant over it, the build chooses gains that are stable on
    all of it, and the estimator may estimate the parameter online within it.  `value` is
    the design point and lies inside."""
    name: str
    value: float
    unit: str = ""
    description: str = ""
    min: float | None = None
    max: float | None = None

    @property
    def sym(self) -> sympy.Symbol:
        return symbol(self.name)

    @property
    def uncertain(self) -> bool:
        return self.min is not None and self.max is not None


@dataclass(frozen=True)
class Named:
    """A name bound to an expression: an output, a definition or a state's derivative."""
    name: str
    expr: sympy.Basic

    @property
    def sym(self) -> sympy.Symbol:
        return symbol(self.name)


@dataclass(frozen=True)
class Controller:
    """Controller settings: poles or coefficients per output, optional sample time."""
    poles: Mapping[str, tuple[complex, ...]] | None = None
    coefficients: Mapping[str, tuple[float, ...]] | None = None
    sample_time: float | None = None
    #: (state, band): within |state| < band the law takes the side of its jumps in that state
    #: (a friction's at zero velocity) from the reference's derivative the state is (`law.py`)
    jump_side: tuple[tuple[str, float], ...] = ()
    #: the poles `<name>_step` runs (the law on the estimator's state; None: `poles`, the gains of
    #: `<name>_control` on the full state): a configuration that estimates may be faster
    step_poles: Mapping[str, tuple[complex, ...]] | None = None
    #: the gains of `<name>_step` scheduled on parameters it estimates (None: fixed gains)
    schedule: "Schedule | None" = None
    #: where the controller's model differs from the plant's (None: it is the plant's)
    model: "ControllerModel | None" = None
    #: "accepted": the user ships the law although its internal (zero) dynamics are unstable (a
    #: non-minimum-phase plant tracked exactly); None: such a law is refused with the cause
    internal_dynamics: str | None = None


@dataclass(frozen=True)
class ControllerModel:
    """`controller: model:`: where the model the law and the estimator are made from differs from the
    plant they run on.  `parameters`: the controller's values (a parameter of the plant, or one of
    the controller's model only); `definitions`: the controller's own expressions for definitions of
    the plant (a friction's sign smoothed); `choices`: parameters whose controller value `synth
    design` chooses inside [min, max] (the value given, else the geometric mean, until it has)."""
    parameters: tuple[tuple[str, float], ...] = ()
    definitions: tuple[str, ...] = ()
    choices: tuple[tuple[str, float, float], ...] = ()


@dataclass(frozen=True)
class Schedule:
    """`controller: schedule:`: the gains `<name>_step` runs, interpolated multilinearly between poles
    given at the corners of the box of estimated parameters `over` (each at its declared min or
    max), on the estimates of those parameters.  Corner k has over[i] at its max where bit i of k is
    set (corner 0: every one at its min)."""
    over: tuple[str, ...]
    #: the poles per output at each corner, in corner order; None: every corner at the model's
    #: poles (a flat schedule, for `synth design` to shape)
    step_poles: tuple[Mapping[str, tuple[complex, ...]], ...] | None = None

    @property
    def corners(self) -> int:
        return 2 ** len(self.over)

    def corner_at(self, k: int) -> dict[str, str]:
        """Corner k as {parameter: "min" or "max"} (bit i of k set: over[i] at its max)."""
        return {name: "max" if k >> i & 1 else "min" for i, name in enumerate(self.over)}

    def corner_label(self, k: int) -> str:
        """Corner k in words ("E_oil max, m_ta min")."""
        return ", ".join(f"{name} {side}" for name, side in self.corner_at(k).items())


@dataclass(frozen=True)
class Limit:
    """A physical limit of the plant that acts: the state is held at [min, max]; with `stop`, the
    named state (a velocity) is set to 0 where it would push the state further out (an end stop)."""
    state: str
    min: float | None = None
    max: float | None = None
    stop: str | None = None


@dataclass(frozen=True)
class Actuator:
    """How the plant receives an input: `delay` whole samples, a first-order `lag` [s] (sampled),
    a `rate_limit` [1/s], and a valve `overlap`: no flow while |u| <= overlap, u - sign(u) overlap
    beyond it."""
    input: str
    delay: int = 0
    lag: float = 0.0
    rate_limit: float | None = None
    overlap: float = 0.0


@dataclass(frozen=True)
class Plant:
    """What a scenario's plant differs in from the controller's model: parameters, limits, actuators."""
    parameters: Mapping[str, float] = field(default_factory=dict)
    limits: tuple[Limit, ...] = ()
    actuators: tuple[Actuator, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """A closed-loop experiment: expressions of t for references and disturbances."""
    name: str
    duration: float
    sample_time: float
    reference: Mapping[str, sympy.Expr]
    disturbance: Mapping[str, sympy.Expr]
    initial_state: Mapping[str, float]
    disturbance_derivatives: str = "exact"
    plant: Plant = field(default_factory=Plant)
    #: sensors: the loop runs `<name>_step` on measurements when this is not empty
    sensors: tuple[Sensor, ...] = ()
    seed: int = 0


def plant_of(model: "Model") -> "Model":
    """The plant a controller made from `model` runs on: the model as written, without what
    `controller.model` changes for the controller."""
    return model.plant if model.plant is not None else model


def key_line(lines: Mapping[str, int], key: str) -> int | None:
    """The line of dotted `key` in a document's line table, else of its nearest enclosing key."""
    line = lines.get(key)
    head = key
    while line is None and "." in head:
        head = head.rsplit(".", 1)[0]
        line = lines.get(head)
    return line


@dataclass(frozen=True)
class Model:
    """A plant model; `dynamics[i]` is the time derivative of `states[i]`."""
    name: str
    states: tuple[Variable, ...]
    inputs: tuple[Variable, ...]
    disturbances: tuple[Variable, ...]
    outputs: tuple[Named, ...]
    parameters: tuple[Parameter, ...]
    definitions: tuple[Named, ...]
    dynamics: tuple[sympy.Basic, ...]
    controller: Controller | None = None
    scenarios: tuple[Scenario, ...] = ()
    description: str = ""
    measurements: tuple[Measurement, ...] = ()
    estimator: EstimatorSpec | None = None
    #: output name -> its reference prefilter (order r + 1): a corner [rad/s] (all poles there) or the poles
    reference_filter: Mapping[str, float | tuple[complex, ...]] | None = None
    source: str = "<python>"
    #: dotted key -> line in the source file, for error messages
    lines: Mapping[str, int] = field(default_factory=dict, compare=False, repr=False)
    #: the digest of the document the model was read from (`loader.document_digest`; empty for a
    #: model built in Python): a recorded design applies to the model whose digest it names.
    #: `dataclasses.replace` keeps it: a model changed in Python after loading that should not
    #: ship its file's recorded design gets `digest=""`
    digest: str = field(default="", compare=False, repr=False)
    #: the units of its quantities, checked and inferred (`dimensions.UnitReport`; None: not checked)
    units: Any = field(default=None, compare=False, repr=False)
    #: the plant as the file writes it, where `controller.model` makes the controller's model (this
    #: one) differ from it; None: the controller's model is the plant's (`plant_of`)
    plant: "Model | None" = None

    def where(self, key: str) -> dict[str, Any]:
        """Location keywords for an error about `key` (file, line, key)."""
        return {"file": self.source, "line": key_line(self.lines, key), "key": key}

    @property
    def internal_dynamics_accepted(self) -> bool:
        """Has the user declared the internal dynamics accepted (controller.internal_dynamics)?"""
        return self.controller is not None and self.controller.internal_dynamics == "accepted"

    @property
    def state_syms(self) -> tuple[sympy.Symbol, ...]:
        return tuple(s.sym for s in self.states)

    @property
    def input_syms(self) -> tuple[sympy.Symbol, ...]:
        return tuple(s.sym for s in self.inputs)

    @property
    def disturbance_syms(self) -> tuple[sympy.Symbol, ...]:
        return tuple(s.sym for s in self.disturbances)

    @property
    def parameter_values(self) -> dict[sympy.Symbol, float]:
        return {p.sym: p.value for p in self.parameters}

    @classmethod
    def build(cls, name: str, *, states: Mapping[str, sympy.Basic],
              inputs: Sequence[str | Variable], outputs: Mapping[str, sympy.Basic],
              disturbances: Sequence[str | Variable] = (),
              parameters: Mapping[str, float] | Sequence[Parameter] = (),
              definitions: Mapping[str, sympy.Basic] | None = None,
              controller: Controller | Mapping[str, Any] | None = None,
              state_info: Mapping[str, Variable] | None = None,
              description: str = "") -> "Model":
        """Build a model from SymPy expressions (use `synth.symbol` for names).

        `states` maps each state name to its time derivative, in order.  Inputs
        and disturbances are names or `Variable`s (with limits).  `controller`
        is a `Controller` or a mapping like the YAML section.

        Example:
            >>> from synth.model.expressions import symbol
            >>> x, u = symbol("x"), symbol("u")
            >>> Model.build("m", states={"x": -x + u}, inputs=["u"], outputs={"y": x}).name
            'm'
        """
        def var(item):
            return item if isinstance(item, Variable) else Variable(str(item))
        info = state_info or {}
        params = (tuple(parameters) if not isinstance(parameters, Mapping) else
                  tuple(Parameter(k, float(v)) for k, v in parameters.items()))
        if isinstance(controller, Mapping):
            controller = controller_from_mapping(controller, {}, "<python>")
        model = cls(name=name,
                    states=tuple(info.get(k, Variable(k)) for k in states),
                    inputs=tuple(var(i) for i in inputs),
                    disturbances=tuple(var(d) for d in disturbances),
                    outputs=tuple(Named(k, _expr(v)) for k, v in outputs.items()),
                    parameters=params,
                    definitions=order_definitions(
                        [Named(k, _expr(v)) for k, v in (definitions or {}).items()],
                        lambda n: {"key": f"definitions.{n}"}),
                    dynamics=tuple(_expr(v) for v in states.values()),
                    controller=controller, description=description)
        check_model(model)
        return model


def _expr(value: Any) -> sympy.Basic:
    if isinstance(value, sympy.Basic):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return number(value)
    raise ModelError(f"expected a SymPy expression or a number, got {type(value).__name__} "
                     "(strings are parsed only from model files)")


#: the most definitions a model may have
MAX_DEFINITIONS = 1000


def order_definitions(definitions: Sequence[Named], where) -> tuple[Named, ...]:
    """Definitions in dependency order; a cycle is an error naming its members.

    `where(name)` gives the error location keywords for a definition.  Depth-first
    without recursion, so a long chain of definitions costs linear time.

    Example:
        >>> from synth.model.expressions import symbol
        >>> a, b, x = symbol("a"), symbol("b"), symbol("x")
        >>> [d.name for d in order_definitions([Named("b", a + 1), Named("a", x)], lambda n: {})]
        ['a', 'b']
    """
    if len(definitions) > MAX_DEFINITIONS:
        raise ModelError(f"more than {MAX_DEFINITIONS} definitions", **where(definitions[MAX_DEFINITIONS].name))
    by_sym = {d.sym: d for d in definitions}
    done: dict[sympy.Symbol, Named] = {}
    for first in definitions:
        if first.sym in done:
            continue
        path = [first.sym]
        on_path = {first.sym}
        todo = [iter(sorted(first.expr.free_symbols & by_sym.keys(), key=str))]
        while todo:
            dep = next(todo[-1], None)
            if dep is None:
                todo.pop()
                sym = path.pop()
                on_path.discard(sym)
                done[sym] = by_sym[sym]
                continue
            if dep in done:
                continue
            if dep in on_path:
                cycle = path[path.index(dep):] + [dep]
                raise ModelError("cyclic definitions: " + " -> ".join(map(str, cycle)), **where(str(dep)))
            path.append(dep)
            on_path.add(dep)
            todo.append(iter(sorted(by_sym[dep].expr.free_symbols & by_sym.keys(), key=str)))
    return tuple(done.values())


def inline_definitions(definitions) -> dict[sympy.Symbol, sympy.Basic]:
    """Each definition's symbol -> its expression with the earlier definitions written out;
    `definitions` are (symbol, expression) pairs or `Named`, in dependency order.

    Example:
        >>> a, b, x = symbol("a"), symbol("b"), symbol("x")
        >>> inline_definitions([(a, x + 1), (b, 2 * a)])[b]
        2*x + 2
    """
    table: dict[sympy.Symbol, sympy.Basic] = {}
    for item in definitions:
        sym, expr = (item.sym, item.expr) if isinstance(item, Named) else item
        table[sym] = expr.xreplace(table)
    return table


def check_identifier(name: Any, err: dict[str, Any]) -> None:
    """Reject names that are not plain identifiers or that synth reserves."""
    if not isinstance(name, str) or not _IDENT.match(name):
        raise ModelError(f"'{name}' is not a valid name (letters, digits, _; starting with a letter)", **err)
    if "__" in name:
        raise ModelError(f"'{name}': names with '__' are reserved for generated symbols", **err)
    if keyword.iskeyword(name) or name in RESERVED:
        raise ModelError(f"'{name}' is reserved (a keyword, function or constant)", **err)


def _check_generated_prefix(model_name: str, name: str, err: dict[str, Any]) -> None:
    """Names that begin like the C synth generates for this model (m_control, M_NX, M_MAX_U) are refused."""
    for prefix, examples in ((f"{model_name}_", "control, _solve, _params_t, _real_t"),
                             (f"{model_name.upper()}_", "NX, _MAX_<input>, _STATUS_OK")):
        if name.startswith(prefix):
            shown = ", ".join(prefix + e.lstrip("_") for e in examples.split(", "))
            raise ModelError(f"'{name}' collides with the C names generated for model '{model_name}' "
                             f"({shown}, ...): names must not begin with '{prefix}'", **err)


def check_model(model: Model) -> None:
    """Checks shared by both ways of making a model: names, numbers, symbols, cycles."""
    check_identifier(model.name, model.where("name"))
    seen: dict[str, str] = {}
    groups = [("states", model.states), ("inputs", model.inputs),
              ("disturbances", model.disturbances), ("outputs", model.outputs),
              ("parameters", model.parameters), ("definitions", model.definitions)]
    for section, items in groups:
        for item in items:
            err = model.where(f"{section}.{item.name}")
            check_identifier(item.name, err)
            if item.name in seen:
                raise ModelError(f"name '{item.name}' is declared twice "
                                 f"(in {seen[item.name]} and {section})", **err)
            seen[item.name] = section
            _check_generated_prefix(model.name, item.name, err)
    for meas in model.measurements:
        err = model.where(f"measurements.{meas.name}")
        check_identifier(meas.name, err)
        _check_generated_prefix(model.name, meas.name, err)
    if not model.states:
        raise ModelError("the model has no states", **model.where("states"))
    if not model.inputs:
        raise ModelError("the model has no inputs", **model.where("inputs"))
    if not model.outputs:
        raise ModelError("the model has no outputs", **model.where("outputs"))
    if len(model.dynamics) != len(model.states):
        raise ModelError("every state needs exactly one dynamics entry", **model.where("dynamics"))
    for p in model.parameters:
        if not isinstance(p.value, float) or not math.isfinite(p.value):
            raise ModelError(f"parameter value {p.value!r} is not a finite number",
                             **model.where(f"parameters.{p.name}"))
        _check_range(p, model)
    for v in model.states + model.inputs + model.disturbances:
        section = ("states" if v in model.states else "inputs" if v in model.inputs else "disturbances")
        key = f"{section}.{v.name}"
        if v.min is not None and v.max is not None and not v.min < v.max:
            raise ModelError(f"min ({v.min:g}) must be below max ({v.max:g})", **model.where(f"{key}.min"))
        if v.overlap or v.overlap_band:
            if v not in model.inputs:
                raise ModelError("only an input has an overlap", **model.where(key))
            _check_overlap(v, model.where(f"{key}.overlap"), model.where(f"{key}.overlap_band"))
        if v.on_singular is not None:
            where = model.where(f"{key}.on_singular")
            if v not in model.inputs:
                raise ModelError("only an input has an on_singular value", **where)
            if not (isinstance(v.on_singular, float) and math.isfinite(v.on_singular)):
                raise ModelError(f"on_singular {v.on_singular!r} is not a finite number", **where)
            if not ((v.min is None or v.min <= v.on_singular) and (v.max is None or v.on_singular <= v.max)):
                raise ModelError(f"on_singular ({v.on_singular:g}) lies outside the input's limits [min, max]",
                                 **where)
        if v.nominal is not None and not ((v.min is None or v.min <= v.nominal)
                                          and (v.max is None or v.nominal <= v.max)):
            raise ModelError(f"nominal ({v.nominal:g}) lies outside [min, max]", **model.where(f"{key}.nominal"))
    _check_symbols(model)


def _check_range(p: Parameter, model: Model) -> None:
    """A declared range: both bounds, finite, min < max, and the design value inside."""
    if p.min is None and p.max is None:
        return
    key = f"parameters.{p.name}"
    for bound in ("min", "max"):
        value = getattr(p, bound)
        if value is None:
            other = "max" if bound == "min" else "min"
            raise ModelError(f"a range needs both min and max ({other} is given)", **model.where(f"{key}.{other}"))
        if not isinstance(value, float) or not math.isfinite(value):
            raise ModelError(f"{bound} {value!r} is not a finite number", **model.where(f"{key}.{bound}"))
    if not p.min < p.max:
        raise ModelError(f"min ({p.min:g}) must be below max ({p.max:g})", **model.where(f"{key}.min"))
    if not p.min <= p.value <= p.max:
        raise ModelError(f"the range [{p.min:g}, {p.max:g}] does not contain the value {p.value:g}",
                         **model.where(f"{key}.value" if f"{key}.value" in model.lines else key))


def _check_overlap(v: Variable, at_overlap: dict[str, Any], at_band: dict[str, Any]) -> None:
    """A valve overlap needs the input's range around 0, lies inside it, and leaves room for its band."""
    if v.overlap > 0 and (v.min is None or v.max is None or not v.min < 0 < v.max):
        raise ModelError("an overlap needs the input's min < 0 < max (the valve's range)", **at_overlap)
    span = min([abs(b) for b in (v.min, v.max) if b is not None] or [math.inf])
    if not (math.isfinite(v.overlap) and 0 <= v.overlap < span):
        raise ModelError(f"overlap {v.overlap:g} is outside the input's range (0 <= overlap < {span:g})", **at_overlap)
    if v.overlap > 0 and not (math.isfinite(v.overlap_band) and 0 < v.overlap_band < span - v.overlap):
        raise ModelError(f"overlap_band {v.overlap_band:g} must lie in (0, {span - v.overlap:g})", **at_band)


def _check_symbols(model: Model) -> None:
    base = {s.sym for s in model.states + model.inputs + model.disturbances + model.parameters}
    defined = set(base)
    for d in model.definitions:
        _check_expr(model, d.expr, defined, f"definitions.{d.name}", model.definitions)
        defined.add(d.sym)
    for o in model.outputs:
        _check_expr(model, o.expr, defined, f"outputs.{o.name}", model.definitions)
        if o.expr.free_symbols & set(model.input_syms + model.disturbance_syms):
            raise ModelError("an output may depend on the states only", **model.where(f"outputs.{o.name}"))
    for s, f in zip(model.states, model.dynamics):
        _check_expr(model, f, defined, f"dynamics.{s.name}", model.definitions)
    for meas in model.measurements:
        key = f"measurements.{meas.name}"
        _check_expr(model, meas.expr, defined, key, model.definitions)
        if meas.expr.free_symbols & set(model.input_syms):
            raise ModelError("a measurement may depend on states, disturbances and parameters only, "
                             "not on an input", **model.where(key))


def _check_expr(model: Model, expr: sympy.Basic, defined: set, key: str,
                definitions: Sequence[Named]) -> None:
    if not isinstance(expr, sympy.Expr):
        raise ModelError("expected a numeric expression, got a condition", **model.where(key))
    names = {d.sym for d in definitions}
    for s in expr.free_symbols:
        if s not in defined:
            if s in names:
                raise ModelError(f"definition '{s}' is used before it is defined "
                                 "(definitions are ordered; cycles are not allowed)", **model.where(key))
            raise ModelError(f"unknown symbol '{s}'", **model.where(key))
    bad = [a for a in expr.atoms(sympy.Function) if isinstance(a, sympy.core.function.AppliedUndef)]
    if bad:
        raise ModelError(f"unknown function '{bad[0].func}'", **model.where(key))
    reason = not_real_reason(expr)
    if reason:
        raise ModelError(f"expression is not real and finite: {reason}", **model.where(key))


def parameter_value(raw: Any, err: dict[str, Any]) -> float:
    """A parameter's numeric value from YAML: a number or numeric string, finite."""
    if isinstance(raw, bool) or not isinstance(raw, (int, float, str)):
        raise ModelError(f"parameter value {raw!r} is not a number", **err)
    shown = repr(raw) if len(repr(raw)) <= 40 else repr(raw)[:37] + "..."
    try:
        value = float(raw)
    except ValueError:
        raise ModelError(f"parameter value {shown} is not a number", **err) from None
    except OverflowError:
        raise ModelError(f"parameter value {shown} is beyond double precision", **err) from None
    if not math.isfinite(value):
        raise ModelError(f"parameter value {shown} is not a finite number", **err)
    return value


__all__ = ["Model", "Variable", "Parameter", "Named", "Controller", "Schedule", "Scenario", "Measurement", "inline_definitions",
           "EstimatorSpec", "Sensor",
           "check_model", "check_identifier", "parameter_value"]


#: the parameters a schedule may follow (2^n corners of gains)
MAX_SCHEDULED = 3


def controller_from_mapping(raw: Mapping[str, Any], lines: Mapping[str, int], file: str) -> Controller:
    """The `controller:` section as a `Controller` (poles are checked later, per output).

    Example:
        >>> controller_from_mapping({"poles": {"y": [-1, "-2+1j", "-2-1j"]}}, {}, "m.yaml").poles
        {'y': ((-1+0j), (-2+1j), (-2-1j))}
    """
    def err(key: str) -> dict[str, Any]:
        return {"file": file, "line": lines.get(key, lines.get("controller")), "key": key}
    allowed = keys("controller")
    for k in raw:
        if k not in allowed:
            raise ModelError(f"unknown key '{k}' (allowed: {', '.join(sorted(allowed))})", **err(f"controller.{k}"))
    if raw.get("internal_dynamics") not in (None, "accepted"):
        raise ModelError("the only value is 'accepted' (ship the law although its internal dynamics are unstable)",
                         **err("controller.internal_dynamics"))
    if ("poles" in raw) == ("coefficients" in raw):
        raise ModelError("give exactly one of 'poles' or 'coefficients'", **err("controller"))
    section = "poles" if "poles" in raw else "coefficients"
    for other in ("step_poles", "schedule"):
        if other in raw and section != "poles":
            raise ModelError(f"{other} go with poles: give the full-state configuration's poles too",
                             **err(f"controller.{other}"))
    if "step_poles" in raw and "schedule" in raw:
        raise ModelError("give step_poles or a schedule, not both: the schedule's step_poles are the gains of "
                         "<name>_step at each corner", **err("controller.schedule"))

    def per_output(section: str, given=None, where=None) -> dict[str, tuple]:
        where = where or f"controller.{section}"
        given = raw[section] if given is None else given
        if not isinstance(given, Mapping) or not given:
            raise ModelError("expected a mapping output -> list", **err(where))
        parsed: dict[str, tuple] = {}
        for out, values in given.items():
            key = f"{where}.{out}"
            if not isinstance(values, (list, tuple)) or not values:
                raise ModelError("expected a non-empty list", **err(key))
            parsed[str(out)] = tuple(pole_value(v, err(key)) if section != "coefficients"
                                     else parameter_value(v, err(key)) for v in values)
        return parsed
    parsed = per_output(section)
    step_poles = per_output("step_poles") if "step_poles" in raw else None
    schedule = _schedule(raw["schedule"], err, per_output) if "schedule" in raw else None
    sample_time = None
    if raw.get("sample_time") is not None:
        sample_time = parameter_value(raw["sample_time"], err("controller.sample_time"))
        if sample_time <= 0:
            raise ModelError("sample_time must be positive", **err("controller.sample_time"))
    jump_side = []
    if raw.get("jump_side") is not None:
        if not isinstance(raw["jump_side"], Mapping) or not raw["jump_side"]:
            raise ModelError("expected a mapping state -> band (the |state| below which the reference picks "
                             "the side)", **err("controller.jump_side"))
        for state, band in raw["jump_side"].items():
            value = parameter_value(band, err(f"controller.jump_side.{state}"))
            if not value > 0:
                raise ModelError("the band must be positive", **err(f"controller.jump_side.{state}"))
            jump_side.append((str(state), value))
    return Controller(poles=parsed if section == "poles" else None,
                      coefficients=parsed if section == "coefficients" else None,
                      sample_time=sample_time, jump_side=tuple(jump_side), step_poles=step_poles,
                      schedule=schedule, internal_dynamics=raw.get("internal_dynamics"))


def _schedule(raw: Any, err, per_output) -> Schedule:
    """`controller.schedule` ({over: [names], step_poles: [{at: {name: min|max}, <output>: [poles]}]})
    as a `Schedule` with its corners in order (whether `over` is estimated is the loader's check)."""
    where = "controller.schedule"
    if not isinstance(raw, Mapping):
        raise ModelError("expected a mapping with 'over' (the estimated parameters the gains follow) and "
                         "optionally 'step_poles' (the poles at each corner of their box)", **err(where))
    allowed = keys("controller.schedule")
    for k in raw:
        if k not in allowed:
            raise ModelError(f"unknown key '{k}' (allowed: {', '.join(sorted(allowed))})", **err(f"{where}.{k}"))
    over = raw.get("over")
    if isinstance(over, str):
        over = [over]
    if not isinstance(over, (list, tuple)) or not over or not all(isinstance(o, str) for o in over):
        raise ModelError("expected the names of estimated parameters (a name or a list)", **err(f"{where}.over"))
    if len(set(over)) != len(over):
        raise ModelError("a parameter is named twice", **err(f"{where}.over"))
    if len(over) > MAX_SCHEDULED:
        raise ModelError(f"at most {MAX_SCHEDULED} parameters (each doubles the gains `_step` keeps)",
                         **err(f"{where}.over"))
    if raw.get("step_poles") is None:
        return Schedule(tuple(over))
    given = raw["step_poles"]
    n = 2 ** len(over)
    if not isinstance(given, (list, tuple)) or len(given) != n:
        raise ModelError(f"expected a list of the {n} corners of the box of {', '.join(over)}, each "
                         f"{{at: {{{over[0]}: min}}, <output>: [poles]}}", **err(f"{where}.step_poles"))
    corners: list = [None] * n
    for i, entry in enumerate(given):
        key = f"{where}.step_poles.{i}"
        if not isinstance(entry, Mapping) or not isinstance(entry.get("at"), Mapping):
            raise ModelError("expected {at: {parameter: min|max, ...}, <output>: [poles]}", **err(key))
        at = entry["at"]
        if set(at) != set(over) or not all(at[o] in ("min", "max") for o in over):
            raise ModelError(f"'at' gives each of {', '.join(over)} as min or max", **err(key))
        k = sum(1 << j for j, o in enumerate(over) if at[o] == "max")
        if corners[k] is not None:
            raise ModelError("this corner is given twice", **err(key))
        corners[k] = per_output("step_poles", {o: v for o, v in entry.items() if o != "at"}, key)
    return Schedule(tuple(over), tuple(corners))


def pole_value(value: Any, err: dict[str, Any]) -> complex:
    """A pole from YAML: a number or a literal such as "-50+50j", finite (nothing is evaluated)."""
    if isinstance(value, bool):
        raise ModelError(f"pole {value!r} is not a number", **err)
    try:
        # complex() parses a literal like "-50+50j"; it evaluates nothing.
        z = complex(value.replace(" ", "")) if isinstance(value, str) else complex(value)
    except OverflowError:   # an integer of 309 digits
        raise ModelError(f"pole {str(value)[:40]} is beyond double precision", **err) from None
    except (TypeError, ValueError):
        raise ModelError(f"pole {str(value)[:40]!r} is not a number (write complex poles as \"-50+50j\")",
                         **err) from None
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise ModelError(f"pole {value!r} is not finite", **err)
    return z
