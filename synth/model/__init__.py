"""Model stage: the expression whitelist, the Model dataclasses and the YAML loader."""
