"""The deck JSON Schema (gustloads deck-schema) against every deck and the bad-input corpus.

The loader is the authority. The schema must accept every deck of decks/ and
refuse every corpus deck, except those refused for a rule the schema lists as
not stated (NOT_IN_SCHEMA); for those the test checks that the schema indeed
accepts them, so the list below cannot go stale. Corpus decks that are not
loadable YAML data (tags, aliases, syntax) give the schema no instance.
"""

import json
from pathlib import Path

import pytest

from gustloads.deck.json_schema import NOT_IN_SCHEMA, deck_schema
from gustloads.deck.yamlio import _compose
from gustloads.errors import DeckError

jsonschema = pytest.importorskip("jsonschema")

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "deck" / "corpus"

ACCEPTED_BY_DESIGN = {
    "aero_mach_outside_aero_sets": "models", "mach_outside_aero_sets": "models",
    "control_improper_tf": "models", "control_unknown_sensor": "models",
    "cs25_without_altitude": "units of the mode", "flight_combination": "flight key combinations",
    "flight_aero_mach_tolerance_alone": "flight key combinations",
    "density_nan": "NaN", "gradient_nan": "NaN", "speed_nan": "NaN",
    "duplicate_case": "expansion", "everything_excluded": "expansion",
    "huge_product": "expansion", "max_cases_argument": "expansion",
    "max_cases_in_deck": "expansion",
    "include_absolute": "files", "include_bad_value": "files", "include_cycle": "files",
    "include_escape": "files", "include_missing": "files", "include_not_mapping": "files",
    "include_python_tag": "files", "include_self": "files", "model_file_device": "files",
    "model_file_is_folder": "files", "model_file_missing": "files",
    "psd_file_bad_row": "files", "psd_file_device": "files", "psd_file_missing": "files",
    "n_gradients_without_cs25": "gust key pairs", "psd_grid_fmax_below_fmin": "grids",
    "unknown_control_law": "references",
}
"""Corpus decks the schema accepts, each with its NOT_IN_SCHEMA kind."""


@pytest.fixture(scope="module")
def validator():
    schema = deck_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _instance(path: Path):
    """The deck's loaded data, or None when the loader refuses it as YAML."""
    try:
        root, _ = _compose(path.read_bytes().decode("utf-8"), str(path))
    except (DeckError, UnicodeDecodeError):
        return None
    return root


def test_every_deck_is_valid(validator):
    decks = sorted((ROOT / "decks").glob("*.yaml"))
    assert len(decks) >= 4
    for deck in decks:
        errors = [e.message for e in validator.iter_errors(_instance(deck))]
        assert not errors, (deck.name, errors[:3])


def test_the_schema_refuses_what_the_loader_refuses(validator):
    cases = sorted(CORPUS.glob("*.yaml"))
    assert len(cases) >= 100
    assert set(ACCEPTED_BY_DESIGN.values()) <= set(NOT_IN_SCHEMA)
    yaml_level, refused = [], []
    for path in cases:
        root = _instance(path)
        if root is None:
            yaml_level.append(path.stem)
            continue
        ok = validator.is_valid(root)
        if path.stem in ACCEPTED_BY_DESIGN:
            assert ok, f"{path.stem}: refused by the schema; drop it from ACCEPTED_BY_DESIGN"
        else:
            assert not ok, f"{path.stem}: the schema accepts a deck the loader refuses"
            refused.append(path.stem)
    assert len(refused) >= 55 and len(yaml_level) >= 15


def test_cli_prints_the_schema(capsys):
    from gustloads.cli import main

    main(["deck-schema"])
    schema = json.loads(capsys.readouterr().out)
    assert schema["$schema"].endswith("2020-12/schema")
    assert set(schema["properties"]) == set(schema["propertyNames"]["enum"])
    for kind in NOT_IN_SCHEMA:
        assert kind in schema["description"]
