"""The keys a model file may hold, section by section, each with what it means: the loader refuses
every other key with these lists, and the documentation's model-format reference is generated from
them (docs/reference/model-format.md), so the two cannot drift.

A section is named by its path in the file, `<name>` standing for any name the model declares.

Example:
    >>> sorted(SECTIONS["inputs.<name>.fallback"])
    ['after', 'rate', 'sensors', 'then']
    >>> keys("scenarios.<name>.plant") == {"parameters", "limits", "actuators"}
    True
"""
from __future__ import annotations

#: section path -> {key: what it means}; in the order the reference shows them
SECTIONS: dict[str, dict[str, str]] = {
    "": {
        "name": "the model's name: a C identifier, the prefix of every generated name (required)",
        "description": "free text, written into the report",
        "time_unit": "the unit of t and of every d/dt (s by default)",
        "states": "the states in order: a description, or a mapping of the keys below",
        "inputs": "the inputs in order (required); the model must be input-affine, piecewise where "
                  "conditions involve inputs",
        "disturbances": "unknown inputs the law attenuates, each with its keys below",
        "outputs": "each output's expression of the states (required); as many as inputs",
        "parameters": "named constants: a number, a quantity (\"80 bar\"), or a mapping",
        "definitions": "named sub-expressions, in any order, without cycles",
        "dynamics": "each state's time derivative (or `mechanics` instead)",
        "mechanics": "a Lagrangian or manipulator form the dynamics are derived from",
        "controller": "the law's poles or coefficients and its sample time",
        "scenarios": "closed-loop experiments for simulate, design and the build's verification",
        "measurements": "the sensors the firmware reads: with them the build writes <name>_step",
        "estimator": "how <name>_step reconstructs what is not measured (an EKF, or derivative filters)",
        "reference_filter": "per output, a prefilter the raw setpoint goes through in <name>_step",
    },
    "states.<name>": {
        "description": "free text",
        "unit": "the state's unit (m, mm, m/s^2, bar, ...)",
        "min": "the least value the plant may have (a number or a quantity)",
        "max": "the largest value the plant may have",
        "nominal": "a typical value (where the model is only defined in a range)",
    },
    "inputs.<name>": {
        "description": "free text",
        "unit": "the input's unit",
        "min": "the actuator's lower limit: the C never commands less",
        "max": "the actuator's upper limit: the C never commands more",
        "nominal": "a typical value",
        "overlap": "a valve's overlap the firmware compensates (a parameter's name or a number)",
        "overlap_band": "the band around 0 in which the compensation is linear",
        "on_singular": "the input while the decoupling matrix is singular (else its fallback)",
        "lag": "the actuator's first-order lag in time: a number, or a range (value, min, max)",
        "delay": "the command's delay in whole samples: a number, or a range",
        "fallback": "what <name>_step commands while a sensor it watches has had no fused reading for a time",
    },
    "inputs.<name>.fallback": {
        "after": "the time-out (\"100 ms\")",
        "then": "hold (the last command), close (0 inside the limits) or rate (toward the law's command)",
        "rate": "with then: rate, the most the command moves per second",
        "sensors": "the measurements it watches (default: every one)",
    },
    "inputs.<name>.lag": {
        "value": "the value the controller's model takes",
        "min": "the least lag the plant may have",
        "max": "the largest lag the plant may have",
    },
    "disturbances.<name>": {
        "description": "free text",
        "unit": "the disturbance's unit",
        "min": "the least value it may take",
        "max": "the largest value it may take",
        "nominal": "a typical value",
    },
    "parameters.<name>": {
        "value": "the value (a number or a quantity with its unit) (required)",
        "unit": "the parameter's unit",
        "description": "free text",
        "min": "the least value the real plant may have: design and build verify the law there",
        "max": "the largest value the real plant may have",
    },
    "mechanics": {
        "coordinates": "the generalized coordinates (states, in order)",
        "velocities": "each coordinate's velocity state",
        "kinetic": "the kinetic energy",
        "potential": "the potential energy",
        "forces": "the generalized forces on each coordinate",
        "mass_matrix": "the mass matrix, instead of the kinetic energy (manipulator form)",
    },
    "controller": {
        "poles": "per output, as many poles as its relative degree (complex ones in pairs)",
        "coefficients": "per output, the error ODE's coefficients c_0 ... c_{r-1}, instead of poles",
        "sample_time": "the controller's period: the sampled error loop and the loop as it runs are checked",
        "jump_side": "per state, a band within which the law's jumps in it take the reference's side",
        "step_poles": "the poles <name>_step runs on the estimates (default: poles)",
        "schedule": "<name>_step's gains scheduled on estimated parameters, instead of step_poles",
        "model": "where the controller's model differs from the plant's",
        "internal_dynamics": "accepted: ship the law although its internal dynamics are not stable",
    },
    "controller.schedule": {
        "over": "the estimated parameters the gains are scheduled on",
        "step_poles": "the poles at each corner of their box (synth design chooses them)",
    },
    "controller.model": {
        "parameters": "parameters whose value in the controller's model differs from the plant's",
        "definitions": "definitions the controller's model writes otherwise (a smoothed friction)",
    },
    "controller.model.parameters.<name>": {
        "value": "the value in the controller's model",
        "min": "the least value synth design may choose",
        "max": "the largest value synth design may choose",
        "unit": "its unit (a parameter only the controller's model has)",
        "description": "free text",
    },
    "measurements.<name>": {
        "expr": "what the sensor reads, an expression of states, inputs and disturbances",
        "unit": "the reading's unit",
        "description": "free text",
        "noise": "the sensor's standard deviation",
    },
    "estimator": {
        "type": "ekf (default where a state is not measured) or filters (derivative filters)",
        "process_noise": "per state or disturbance, the process noise per square root of a second",
        "initial_std": "per state or disturbance, the initial uncertainty",
        "substeps": "RK4 substeps of the EKF's prediction per sample",
        "filter_corner": "the derivative filters' corner frequency",
        "parameters": "parameters the EKF estimates online (each with a declared range)",
        "jumps": "plain, or expected: the law's jumps in an estimated state taken in expectation",
        "lags": "per input, an actuator lag the EKF models as a state",
    },
    "scenarios.<name>": {
        "duration": "the run's length",
        "sample_time": "the controller's period (zero-order hold)",
        "reference": "each output's reference, an expression of t",
        "disturbance": "each disturbance, an expression of t",
        "initial_state": "the plant's state at t = 0",
        "plant": "the plant the run meets where it differs from the model",
        "disturbance_derivatives": "exact (the symbolic derivatives) or estimated",
        "sensors": "per measurement, what the firmware reads",
        "seed": "the seed of the sensors' noise",
    },
    "scenarios.<name>.sensors.<name>": {
        "resolution": "the reading's quantization step",
        "noise": "the noise's standard deviation",
        "delay": "the reading's delay in samples",
        "bias": "a constant offset",
        "present": "false: the sensor is missing in this run",
    },
    "scenarios.<name>.plant": {
        "parameters": "parameter values (or factors) of the plant this run meets",
        "limits": "end stops and bounds of the plant's states",
        "actuators": "per input, what the real actuator adds",
    },
    "scenarios.<name>.plant.parameters.<name>": {
        "value": "the plant's value",
        "factor": "the plant's value as a factor of the model's",
    },
    "scenarios.<name>.plant.limits.<name>": {
        "min": "the state is held at this bound",
        "max": "the state is held at this bound",
        "stop": "the velocity set to zero where it pushes further out (an end stop)",
    },
    "scenarios.<name>.plant.actuators.<name>": {
        "delay": "the command's delay in samples",
        "lag": "a first-order lag in time",
        "rate_limit": "the most the input moves per second",
        "overlap": "a valve overlap the plant has",
    },
}

def keys(section: str) -> set[str]:
    """The keys `section` accepts."""
    return set(SECTIONS[section])
