"""The workflow's configuration: its schema, its defaults, and which key of it is wrong,
and why (docs/design.md §2).

The schema (:data:`SCHEMA`, ``config.schema.yaml`` beside this module) is the one source of
every key, its type, bounds and default: the rules validate ``config`` against it before
any job, and the CLI takes its defaults from it (:func:`defaults`). :func:`bad_value` turns
the schema's errors into the one line a user reads, naming the key.
"""

import functools
import os

#: The workflow's config schema (JSON Schema, in YAML).
SCHEMA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "config.schema.yaml")


@functools.lru_cache(maxsize=1)
def schema():
    """The config schema, parsed."""
    import yaml

    with open(SCHEMA) as f:
        return yaml.safe_load(f)


def defaults():
    """Every leaf default of the schema, as ``{"slides.step": 0.1, ...}``."""
    out = {}

    def walk(node, prefix):
        for key, sub in node.get("properties", {}).items():
            if sub.get("type") == "object" and "properties" in sub:
                walk(sub, f"{prefix}{key}.")
            elif "default" in sub:
                out[f"{prefix}{key}"] = sub["default"]

    walk(schema(), "")
    return out


def bad_value(config, schema):
    """The message for the most relevant error of ``config`` under ``schema``, or None.

    ``"config.yaml: bad value for 'contacts.count': 2 is less than the minimum of 4"``;
    an unknown key is named in the message (``'cuont' was unexpected``) and its parent
    is the key.
    """
    import jsonschema

    errors = list(jsonschema.Draft202012Validator(schema).iter_errors(config))
    if not errors:
        return _across(config)
    err = jsonschema.exceptions.best_match(errors)
    path = list(err.absolute_path)
    key = ".".join(str(p) for p in path if isinstance(p, str)) or "(top level)"
    items = "".join(f"item {p + 1}: " for p in path if isinstance(p, int))
    return f"config.yaml: bad value for '{key}': {items}{err.message}"


def _across(config):
    """What the schema cannot say: values bounded by other keys."""
    from ..grasp import hand

    try:
        hand.check(config.get("hand", {}))
    except ValueError as exc:
        return str(exc)
    friction = config.get("friction", {})
    mu = friction.get("mu", 0.5)
    above = [v for v in friction.get("sweep", []) if v > mu]
    if above:
        return (f"config.yaml: bad value for 'friction.sweep': {above[0]} is above "
                f"friction.mu ({mu})")
    return None
