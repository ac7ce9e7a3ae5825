"""Warning kinds per case: each message of a case is recognised on its own."""

from __future__ import annotations

import h5py
from test_results_io import discrete, rest_failed, writer

from gustloads.warnsummary import (
    SEPARATOR,
    join_warnings,
    kinds_of,
    same_warnings,
    split_warnings,
    summarize_warnings,
)

KNOWN = "aero at k = 3.1 is beyond the tabulated k range (k_max 2.0); held at the last k"
UNKNOWN = "a warning no kind knows; with a semicolon"


def test_an_unknown_message_beside_a_known_one_counts_as_other():
    text = join_warnings([KNOWN, UNKNOWN])
    assert kinds_of(text) == ["k-extrapolation", "other"]
    s = summarize_warnings(["a", "b"], [text, KNOWN])
    assert {k.kind: k.n_cases for k in s.kinds} == {"k-extrapolation": 2, "other": 1}
    assert s.n_warned == 2


def test_semicolons_inside_messages_do_not_split_them():
    assert split_warnings(join_warnings([KNOWN, UNKNOWN])) == [KNOWN, UNKNOWN]
    assert kinds_of(join_warnings([KNOWN])) == ["k-extrapolation"]


def test_a_newline_inside_a_message_cannot_forge_a_second_message():
    text = join_warnings(["first line\nsecond line"])
    assert SEPARATOR not in text and split_warnings(text) == ["first line second line"]


def test_an_older_file_text_is_read_as_one_message():
    # before 2026-12-18 messages were joined by "; ": the text is one message there
    assert kinds_of(KNOWN + "; " + UNKNOWN) == ["k-extrapolation"]
    assert kinds_of(UNKNOWN) == ["other"] and kinds_of("") == []


def test_the_results_file_stores_one_message_per_line(tmp_path):
    path = tmp_path / "w.h5"
    with writer(path) as w:
        w.write([discrete(0, [10.0, 1.0], [-4.0, -1.0], warnings=(KNOWN, UNKNOWN))]
                + rest_failed({0}))
    with h5py.File(path, "r") as f:
        text = f["cases/warnings"].asstr()[0]
    assert split_warnings(text) == [KNOWN, UNKNOWN]
    assert kinds_of(text) == ["k-extrapolation", "other"]


def test_an_older_file_compares_equal_with_the_same_messages():
    new = join_warnings([KNOWN, UNKNOWN])
    assert same_warnings(KNOWN + "; " + UNKNOWN, new)
    assert not same_warnings(KNOWN, new) and not same_warnings(UNKNOWN + "; " + KNOWN, new)
