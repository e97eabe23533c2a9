"""The workflow's configuration: which key of it is wrong, and why (docs/design.md §2).

The rules validate ``config`` against ``workflow/schemas/config.schema.yaml`` before
any job; :func:`bad_value` turns the schema's errors into the one line a user reads,
naming the key.
"""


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
    friction = config.get("friction", {})
    mu = friction.get("mu", 0.5)
    above = [v for v in friction.get("sweep", []) if v > mu]
    if above:
        return (f"config.yaml: bad value for 'friction.sweep': {above[0]} is above "
                f"friction.mu ({mu})")
    return None
