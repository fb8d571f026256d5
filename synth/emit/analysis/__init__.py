"""Analysis backend: the text and data `synth analyze` prints (`summary`, template in `templates/`);
its subject is the Analysis, before any law, so it is not in the build's registry.
"""
