"""The rational fit of a job solved on a mode family is made on the family object the job
solves on (runner.models.family_of), not on a second copy made for the fit."""

from __future__ import annotations

import pytest

from gustloads.runner import models
from gustloads.runner.methods import solved_model
from gustloads.runner.models import family_of, load_model, solved_on


@pytest.fixture()
def fresh_families(monkeypatch):
    monkeypatch.setattr(models, "_FAMILIES", {})


def test_the_fit_and_the_job_share_one_family_object(fresh_families):
    gta = load_model("builtin:gta")
    job = solved_on(gta, None, [0.0])  # a vertical gust: the symmetric family
    assert job is not gta and job.meta["family"] == "symmetric"
    assert solved_model("builtin:gta", "symmetric") is job
    assert solved_model("builtin:gta") is gta


def test_a_family_asked_for_first_is_the_one_the_job_then_gets(fresh_families):
    gta = load_model("builtin:gta")
    fam = family_of(gta, "antisymmetric")
    assert fam.meta["family"] == "antisymmetric"
    assert solved_on(gta, None, [90.0]) is fam
    assert family_of(gta, "antisymmetric") is fam
    assert family_of(gta, "symmetric") is solved_on(gta, None, [0.0])


def test_the_family_cache_stays_bounded(fresh_families):
    gta = load_model("builtin:gta")
    fam = family_of(gta, "symmetric")
    for n in range(2 * models._FAMILIES_SIZE):
        models._remember(("other", n), gta, gta)
    assert len(models._FAMILIES) == models._FAMILIES_SIZE
    assert ("other", 2 * models._FAMILIES_SIZE - 1) in models._FAMILIES
    # the oldest entry went first; the family is made again, equal in content
    assert (id(gta), "symmetric") not in models._FAMILIES
    again = family_of(gta, "symmetric")
    assert again is not fam and again.structure.mode_names == fam.structure.mode_names
