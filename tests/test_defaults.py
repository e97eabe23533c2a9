"""One source of truth for the workflow's defaults (config.yaml, the schema, the README)."""

import pathlib
import re

import yaml

from regrasp import constants
from regrasp.pipeline import config

REPO = pathlib.Path(__file__).resolve().parents[1]


def _leaves(node, prefix=""):
    out = {}
    for key, value in node.items():
        if isinstance(value, dict):
            out.update(_leaves(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_config_yaml_and_the_schema_agree_on_every_default():
    defaults = config.defaults()
    written = _leaves(yaml.safe_load((REPO / "config.yaml").read_text()))
    assert set(written) == set(defaults), set(written) ^ set(defaults)
    differ = {k: (written[k], defaults[k]) for k in written if written[k] != defaults[k]
              or type(written[k]) is not type(defaults[k])}
    assert not differ, f"config.yaml vs schema default: {differ}"


def test_the_friction_constants_are_the_config_defaults():
    defaults = config.defaults()
    assert defaults["friction.mu"] == constants.MU
    assert defaults["friction.cone_edges"] == constants.CONE_EDGES
    assert defaults["friction.margin"] == constants.MARGIN


def _readme_defaults(doc="docs/config.md"):
    """A document's parameter table as {"a.b": "value as written"} (docs/config.md's by
    default)."""
    readme = (REPO / doc).read_text()
    table = readme.split("| key | default | meaning |", 1)[1].split("\n\n", 1)[0]
    out = {}
    for line in table.strip().splitlines()[1:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        keys = re.findall(r"`([^`]+)`", cells[0])
        # values are comma-separated; a list's commas are inside its brackets
        values = [v.strip().strip("`") for v in re.split(r", (?![^\[]*\])", cells[1])]
        assert len(keys) == len(values), line
        section = keys[0].rsplit(".", 1)[0] + "." if "." in keys[0] else ""
        for key, value in zip(keys, values):
            out[key if "." in key or not section else section + key] = value
    return out


def _check_written(defaults, readme):
    for key, value in defaults.items():
        written = readme[key]
        if value is None:
            assert written == "null", (key, written)
        elif isinstance(value, str):
            assert written == value, key
        elif isinstance(value, list):
            assert yaml.safe_load(written) == value, (key, written, value)
        elif isinstance(value, bool):
            assert written == str(value).lower(), (key, written, value)
        else:
            assert float(written) == value, (key, written, value)


def test_docs_config_documents_every_default():
    defaults = config.defaults()
    written = _readme_defaults()
    assert set(written) == set(defaults), set(written) ^ set(defaults)
    _check_written(defaults, written)


def test_the_readme_s_short_table_gives_the_schema_s_defaults():
    defaults = config.defaults()
    written = _readme_defaults("README.md")
    assert set(written) <= set(defaults), set(written) - set(defaults)
    assert len(written) >= 8
    _check_written({k: defaults[k] for k in written}, written)
