"""The design stage: the poles a build ships, chosen once by `synth design` and recorded beside the model."""
