"""Emitters: ControlLaw -> {path: text}, one backend a folder (c, casadi, manifest, report, proof, fmu,
plant, pil; analysis for `synth analyze`'s text), each with its templates, listed in `registry`;
`options.EmitOptions` is what a build asks of them, `templating` their shared Jinja environment and
`interface_units` the units every backend shows."""
