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
        return None
    err = jsonschema.exceptions.best_match(errors)
    key = ".".join(str(p) for p in err.absolute_path) or "(top level)"
    return f"config.yaml: bad value for '{key}': {err.message}"
