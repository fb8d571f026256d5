"""Benchmark model: a chain of N differential cylinders coupled by springs.

4N states, N valves (each with its own input-sign branch), N outputs (the
piston positions) and one disturbance force on the last cylinder.  Written as
model YAML so the benchmark measures the whole pipeline, loader included.

Example:
    >>> "x1_2" in chain_yaml(2)
    True
"""
from __future__ import annotations

PARAMETERS = """  m_ta: 100.0
  A_A: 3.1172e-3
  phi: 1.6754
  E_oil: 1.2e9
  V_pipeA: 2.0e-4
  V_pipeB: 2.0e-4
  H: 0.5
  B_v: 2.5e-7
  K_v: 1.0
  f_vi: 2000.0
  F_c: 300.0
  F_s: 200.0
  c_s: 0.01
  p0: 80.0e5
  pt: 1.0e5
  k_s: 2.0e5
"""


def chain_yaml(n: int) -> str:
    """Model text of the N-cylinder chain."""
    states, inputs, outputs, defs, dyn, poles = [], [], [], [], [], []
    for i in range(1, n + 1):
        states += [f"  x1_{i}: {{min: 0.0, max: 0.5}}", f"  x2_{i}: velocity {i}",
                   f"  x3_{i}: {{min: 0.0}}", f"  x4_{i}: {{min: 0.0}}"]
        inputs.append(f"  U_{i}: {{min: -1.0, max: 1.0}}")
        outputs.append(f"  y_{i}: x1_{i}")
        defs += [f"  V_A_{i}: V_pipeA + x1_{i}*A_A",
                 f"  V_B_{i}: V_pipeB + (H - x1_{i})*A_A/phi",
                 f"  F_f_{i}: Piecewise((f_vi*x2_{i} + F_c + F_s*exp(-x2_{i}/c_s), x2_{i} >= 0), "
                 f"(f_vi*x2_{i} - F_c - F_s*exp(x2_{i}/c_s), True))",
                 f"  a1_{i}: Piecewise((sign(p0 - x3_{i})*sqrt(Abs(p0 - x3_{i})), U_{i} >= 0), "
                 f"(sign(x3_{i} - pt)*sqrt(Abs(x3_{i} - pt)), True))",
                 f"  a2_{i}: Piecewise((sign(x4_{i} - pt)*sqrt(Abs(x4_{i} - pt)), U_{i} >= 0), "
                 f"(sign(p0 - x4_{i})*sqrt(Abs(p0 - x4_{i})), True))"]
        spring = ""
        if i > 1:
            spring += f" + k_s*(x1_{i - 1} - x1_{i})"
        if i < n:
            spring += f" + k_s*(x1_{i + 1} - x1_{i})"
        load = " - F_d" if i == n else ""
        dyn += [f"  x1_{i}: x2_{i}",
                f"  x2_{i}: ((x3_{i} - x4_{i}/phi)*A_A - F_f_{i}{load}{spring})/m_ta",
                f"  x3_{i}: E_oil/V_A_{i}*(-A_A*x2_{i} + B_v*K_v*a1_{i}*U_{i})",
                f"  x4_{i}: E_oil/V_B_{i}*(A_A/phi*x2_{i} - B_v*K_v*a2_{i}*U_{i})"]
        poles.append(f'    y_{i}: [-300, "-50+50j", "-50-50j"]')
    return "\n".join([
        f"name: cylinder_chain_{n}", "states:", *states, "inputs:", *inputs,
        "disturbances:", "  F_d: {unit: N}", "outputs:", *outputs, "parameters:", PARAMETERS.rstrip(),
        "definitions:", *defs, "dynamics:", *dyn, "controller:", "  poles:", *poles,
        "  sample_time: 0.004", ""])


if __name__ == "__main__":
    import sys
    print(chain_yaml(int(sys.argv[1]) if len(sys.argv) > 1 else 2), end="")
