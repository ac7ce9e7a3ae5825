"""The HTML report: well-formed (html.parser), images decode, no network, labelled loads."""

import base64
import io
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from gustloads.critical import csv_text, json_text, loads_envelope, table_text
from gustloads.report import build_report, default_pairs, warning_kinds
from gustloads.results import read_results

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[2]
QHULL_TOL = 1e-12
"""Distance allowed outside Qhull's facets, relative to the pairs' extent (rounding)."""
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}
DECK = """\
format: gustloads-deck/1
name: report-test
include: gta_controls.yaml
model: builtin:gta
one_g: {root_shear: 18000.0, root_bending: 68000.0}
add_1g: true
control: [open-loop, eq48]
flight: {altitude_ft: 0, eas_kt: [180, 220], aero_mach: 0.3, mach_tolerance: 0.01}
gusts:
  - {kind: discrete, gradient_ft: [40, 200], amplitude_fps: 40.0, direction: both, x0_m: 6.9}
  - {kind: continuous, spectrum: von-karman, scale_ft: 2500.0, sigma_fps: 30.0}
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 50.0, n: 300}
"""


class Checker(HTMLParser):
    """Tag balance of a document, its images and any external reference."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.images, self.external = [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            v = a.get(key) or ""
            if v and not v.startswith(("data:", "#")):
                self.external.append(v)
        if tag == "img":
            self.images.append(a.get("src", ""))
        if tag not in VOID:
            self.stack.append((tag, self.getpos()))

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1][0] != tag:
            self.errors.append(f"</{tag}> at {self.getpos()} closes {self.stack[-1:]}")
        else:
            self.stack.pop()


def check_html(text):
    p = Checker()
    p.feed(text)
    p.close()
    assert not p.errors, p.errors[:5]
    assert not p.stack, p.stack[:5]
    assert text.startswith("<!DOCTYPE html>")
    assert not p.external, p.external[:3]
    # nothing else a browser would fetch: no script, no linked or imported style, no url()
    low = text.lower()
    for word in ("<script", "<link", "@import", "url(", "<iframe", "<object"):
        assert word not in low, word
    from matplotlib.image import imread

    for src in p.images:
        head, data = src.split(",", 1)
        assert head == "data:image/png;base64"
        img = imread(io.BytesIO(base64.b64decode(data, validate=True)), format="png")
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    return p


@pytest.fixture(scope="module")
def gta_results(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    shutil.copy(ROOT / "decks" / "include" / "gta_controls.yaml", d)
    (d / "deck.yaml").write_text(DECK)
    out = d / "r.h5"
    p = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", d / "deck.yaml", "-o",
                        out], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return out


def test_report_is_valid_offline_html_with_decodable_images(gta_results, tmp_path):
    before = gta_results.read_bytes()
    info = build_report(gta_results, tmp_path / "r.html")
    text = (tmp_path / "r.html").read_text()
    p = check_html(text)
    assert len(p.images) == info.n_images == 4  # 2 potatoes, time histories, PSDs
    for words in ("Provenance", "Warnings by kind", "Envelope", "Correlated loads, incremental",
                  "Correlated loads, total", "Potato root_shear / root_bending",
                  "Potato root_bending / root_torsion", "Time histories", "PSDs"):
        assert words in text, words
    r = read_results(gta_results)
    assert r.attrs["content_sha256"] in text and r.attrs["deck_sha256"] in text
    assert "contains every pair: yes" in text
    assert gta_results.read_bytes() == before  # the report never writes the results file


def test_whole_sweep_hull_contains_every_case_pair_as_qhull_finds_it(gta_results):
    """The potato's hull against scipy's Qhull, on the file's own correlated pairs."""
    from scipy.spatial import ConvexHull

    from gustloads.correlated import convex_hull, hull_contains, pairs

    r = read_results(gta_results)
    names = list(r.output_names)
    a, b = names.index("root_bending"), names.index("root_torsion")
    idx = r.correlated_index
    assert idx.size == int(np.sum(r.cases["gust_kind"] == "discrete"))  # every discrete case
    pts = pairs(r.correlated_max, r.correlated_min, a, b) + r.results["p_1g"][idx][:, None,
                                                                                   [a, b]]
    assert pts.shape == (idx.size, 2 * len(names), 2)
    flat = pts.reshape(-1, 2)
    flat = flat[np.all(np.isfinite(flat), axis=1)]
    h = convex_hull(flat)
    ref = ConvexHull(flat)
    np.testing.assert_array_equal(np.sort(h, axis=0), np.sort(flat[ref.vertices], axis=0))
    # every pair inside Qhull's facets (its own half-planes, not our test)
    span = np.ptp(flat, axis=0).max()
    assert np.all(flat @ ref.equations[:, :2].T + ref.equations[:, 2] <= QHULL_TOL * span)
    assert hull_contains(h, flat).all()


def test_report_choices_and_errors(gta_results, tmp_path):
    info = build_report(gta_results, tmp_path / "r.html", outputs=["root_torsion"],
                        pairs_=[("root_torsion", "wingtip_acc")], solve=False)
    text = (tmp_path / "r.html").read_text()
    check_html(text)
    assert info.n_images == 1 and "Potato root_torsion / wingtip_acc" in text
    from gustloads.errors import ResultsError

    with pytest.raises(ResultsError, match="no output 'nope'"):
        build_report(gta_results, tmp_path / "x.html", outputs=["nope"])
    with pytest.raises(ResultsError, match="does not exist"):
        build_report(gta_results, tmp_path / "no" / "x.html")
    assert not (tmp_path / "x.html").exists()


def test_envelope_formats_label_incremental_and_total(gta_results):
    r = read_results(gta_results)
    env = loads_envelope(r)
    assert env.has_1g
    j = r.output_names.index("root_bending")
    c = env.get(j, "max")
    i = list(r.cases["id"]).index(c.case_id)
    assert c.total == r.results["limit_max"][i, j]
    assert c.incremental == pytest.approx(c.total - 68000.0, rel=1e-12)
    assert c.correlated[j] == pytest.approx(c.incremental, rel=1e-12)  # its own peak
    np.testing.assert_array_equal(c.correlated_total, c.correlated + r.results["p_1g"][i])
    # a continuous critical value: +-cov_kj / sigma_j from /covariance
    k = r.output_names.index("aileron.acc")
    cc = env.get(k, "min")
    if cc.kind == "continuous":
        cov = r.covariance_of(cc.index)
        np.testing.assert_allclose(cc.correlated, -cov[:, k] / np.sqrt(cov[k, k]), rtol=1e-15)
    text = table_text(env)
    assert "total = incremental + 1-g load" in text and "root_bending incr." in text
    head = csv_text(env).splitlines()[0].split(",")
    assert "root_bending incremental [N*m]" in head and "root_bending total [N*m]" in head
    assert len(csv_text(env).splitlines()) == 1 + len(env.critical)
    assert '"correlated_total"' in json_text(env)


def test_an_output_no_case_excites_has_no_correlated_loads(gta_results):
    """Vertical gusts only: the GTA's lateral outputs are exactly zero in every case."""
    r = read_results(gta_results)
    env = loads_envelope(r)
    j = r.output_names.index("fin_root_shear")
    assert np.all(r.results["peak_max"][:, j][r.cases["gust_kind"] == "discrete"] == 0.0)
    for side in ("max", "min"):
        c = env.get(j, side)
        assert c.source == "not excited" and c.incremental == 0.0
        assert c.correlated[j] == 0.0
        assert np.isnan(np.delete(c.correlated, j)).all()
    assert "not excited" in table_text(env)
    assert env.get(r.output_names.index("root_bending"), "max").source == "peak instant"


def test_default_pairs_and_warning_kinds():
    names = ("wingtip_acc", "root_shear", "root_bending", "root_torsion", "bending_40")
    assert default_pairs(names) == [(1, 2), (2, 3)]
    assert default_pairs(("lift", "moment_ea", "gust_velocity")) == [(0, 1)]
    kinds = warning_kinds(["a 3 b; c 1.5e-3", "a 4 b", ""])
    assert kinds[0] == ("a # b", 2, "a 3 b") and kinds[1][:2] == ("c #", 1)


def test_deck_report_section_chooses_outputs_and_pairs(tmp_path):
    from gustloads.deck import parse_deck
    from gustloads.errors import DeckError

    deck = DECK.replace("solver:", "report:\n  outputs: [root_torsion]\n  pairs: [[root_torsion, "
                        "wingtip_acc]]\n  n_sigma: 2\nsolver:")
    shutil.copy(ROOT / "decks" / "include" / "gta_controls.yaml", tmp_path)
    d = parse_deck(deck, file=str(tmp_path / "d.yaml"), base_dir=tmp_path)
    assert d.report == {"outputs": ("root_torsion",),
                        "pairs": (("root_torsion", "wingtip_acc"),), "n_sigma": 2.0}
    with pytest.raises(DeckError, match=r"key 'report.pairs\[0\]': expected \[output, output\]"):
        parse_deck(deck.replace("[[root_torsion, wingtip_acc]]", "[[root_torsion]]"),
                   file=str(tmp_path / "d.yaml"), base_dir=tmp_path)
    (tmp_path / "d.yaml").write_text(deck)
    out = tmp_path / "r.h5"
    p = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", tmp_path / "d.yaml", "-o",
                        out, "-q"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    build_report(out, tmp_path / "r.html", solve=False)
    text = (tmp_path / "r.html").read_text()
    assert "Potato root_torsion / wingtip_acc" in text and "Potato root_shear" not in text
    # flags win over the deck
    build_report(out, tmp_path / "r2.html", pairs_=[("root_shear", "root_bending")],
                 solve=False)
    assert "Potato root_shear / root_bending" in (tmp_path / "r2.html").read_text()


def test_envelope_per_gust_axis(gta_results):
    import dataclasses

    r = read_results(gta_results)
    axis = np.where(np.arange(r.n_cases) % 2 == 0, "vertical", "lateral")
    r2 = dataclasses.replace(r, cases={**r.cases, "gust_axis": axis})
    env = loads_envelope(r2)
    assert env.directions == ("all", "lateral", "vertical")
    j = r.output_names.index("root_bending")
    for d, parity in (("vertical", 0), ("lateral", 1)):
        c = env.get(j, "max", d)
        assert c.index % 2 == parity
        mask = (np.arange(r.n_cases) % 2 == parity) & (r.cases["status"] == "ok")
        assert c.total == np.nanmax(np.where(mask, r.results["limit_max"][:, j], np.nan))
    assert env.get(j, "max").total == max(env.get(j, "max", d).total
                                          for d in ("vertical", "lateral"))
    text = table_text(env)
    assert "direction: lateral" in text and "direction: vertical" in text
    assert {row.split(",")[0] for row in csv_text(env).splitlines()[1:]} == {
        "all", "lateral", "vertical"}
