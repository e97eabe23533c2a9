"""The configuration's errors name their key (regrasp.pipeline.config), for every key of the schema.

The test walks src/regrasp/pipeline/config.schema.yaml: each leaf gets a value of the wrong
type and, where the schema bounds it, values just out of range; each section gets an
unknown key. Every such config must be refused with a message naming the key (the
workflow tests run a few of them through Snakemake: the run stops before any job).
"""

import copy
import re
import pathlib

import pytest
import yaml

from regrasp.pipeline import config as settings

REPO = pathlib.Path(__file__).resolve().parents[2]
SCHEMA = yaml.safe_load((REPO / "src" / "regrasp" / "pipeline" / "config.schema.yaml").read_text())
CONFIG = yaml.safe_load((REPO / "config.yaml").read_text())


def _leaves(node, prefix=()):
    for key, sub in node.get("properties", {}).items():
        if sub.get("type") == "object":
            yield from _leaves(sub, prefix + (key,))
        else:
            yield prefix + (key,), sub


def _wrong(spec):
    """Values of ``spec``'s leaf that the schema must refuse (label, value)."""
    kind = spec.get("type")
    out = []
    if isinstance(kind, list):  # a value or null (``[integer, "null"]``)
        (kind,) = [k for k in kind if k != "null"]
    if kind in ("integer", "number"):
        out.append(("a string", "many"))
        out.append(("a list", [1]))
        if kind == "integer":
            out.append(("a fraction", 1.5))
        for bound, step in (("minimum", -1), ("exclusiveMinimum", 0), ("maximum", 1),
                            ("exclusiveMaximum", 0)):
            if bound in spec:
                out.append((f"beyond {bound}", spec[bound] + step * (1 if kind == "integer"
                                                                      else 0.5)))
    elif kind == "boolean":
        out += [("a string", "yes"), ("a number", 1)]
    elif kind == "string":
        out.append(("a number", 5))
        if "enum" in spec:
            out.append(("not one of the choices", "no-such-choice"))
        if spec.get("minLength", 0) > 0:
            out.append(("empty", ""))
    elif kind == "object":  # hand.table
        out += [("a number", 5), ("a key missing", {"up": [0, 0, 1]}),
                ("an unknown key", {"up": [0, 0, 1], "clearance": 0.1, "height": 1}),
                ("a negative clearance", {"up": [0, 0, 1], "clearance": -0.1}),
                ("a short up", {"up": [0, 1], "clearance": 0.1})]
    elif kind == "array":
        out.append(("a string", "x"))
        items = spec.get("items", {})
        if items.get("type") == "array" and "minItems" in items:  # hand.keep_out
            out.append(("an item too short", [[1] * (items["minItems"] - 1)]))
        if "exclusiveMinimum" in items:
            out.append(("an item at its exclusive minimum", [items["exclusiveMinimum"]]))
        if "maxItems" in spec:
            out.append(("too many items", [1] * (spec["maxItems"] + 1)))
    else:
        raise AssertionError(f"a schema leaf of unknown type: {spec}")
    if "not" in spec and "const" in spec["not"]:
        out.append(("the excluded value", spec["not"]["const"]))
    return out


CASES = [(".".join(path), label, value) for path, spec in _leaves(SCHEMA)
         for label, value in _wrong(spec)]


def _set(config, path, value):
    node = config
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value


def test_the_default_config_is_valid():
    assert settings.bad_value(CONFIG, SCHEMA) is None


def test_the_walk_covers_every_leaf_of_the_schema():
    leaves = {".".join(p) for p, _ in _leaves(SCHEMA)}
    assert {c[0] for c in CASES} == leaves
    assert len(leaves) >= 30


@pytest.mark.parametrize("key,label,value", CASES,
                         ids=[f"{k}={label}" for k, label, _ in CASES])
def test_a_wrong_value_names_its_key(key, label, value):
    config = copy.deepcopy(CONFIG)
    _set(config, key.split("."), value)
    message = settings.bad_value(config, SCHEMA)
    assert message is not None, f"{key} = {value!r} ({label}) was accepted"
    # the key, or one inside it (hand.table.clearance)
    assert re.match(rf"config\.yaml: bad value for '{re.escape(key)}(\.\w+)?': ", message), \
        message
    assert "\n" not in message


@pytest.mark.parametrize("section", [None] + [k for k, v in SCHEMA["properties"].items()
                                              if v.get("type") == "object"])
def test_an_unknown_key_is_named(section):
    config = copy.deepcopy(CONFIG)
    node = config if section is None else config.setdefault(section, {})
    node["no_such_key"] = 1
    message = settings.bad_value(config, SCHEMA)
    assert message is not None and "'no_such_key' was unexpected" in message, message
    where = "(top level)" if section is None else section
    assert f"bad value for '{where}'" in message, message


def test_a_sweep_above_the_friction_is_named():
    config = copy.deepcopy(CONFIG)
    config["friction"]["sweep"] = [0.2, 0.7]
    assert settings.bad_value(config, SCHEMA) == (
        "config.yaml: bad value for 'friction.sweep': 0.7 is above friction.mu (0.5)")
    config["friction"]["sweep"] = [0.2, 0]
    assert settings.bad_value(config, SCHEMA).startswith(
        "config.yaml: bad value for 'friction.sweep': item 2: 0 is less than or equal to")


def test_the_defaults_are_the_schema_leaves_defaults():
    """``config.defaults()`` (what the CLI's defaults come from) holds every leaf default of
    the schema file, under its dotted key."""
    from regrasp.pipeline import config

    d = config.defaults()
    want = {}

    def walk(node, prefix):
        for key, sub in node.get("properties", {}).items():
            if sub.get("type") == "object" and "properties" in sub:  # not a nullable leaf
                walk(sub, f"{prefix}{key}.")
            else:
                assert "default" in sub, f"schema key {prefix}{key} has no default"
                want[f"{prefix}{key}"] = sub["default"]

    walk(SCHEMA, "")
    assert d == want and len(d) > 20
    assert config.SCHEMA.endswith("config.schema.yaml")
