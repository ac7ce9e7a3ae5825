"""Results-file integrity: what the checksum covers, bounded readers, a seeded bit-flip fuzzer.

A results file that says complete must be what its run wrote: every dataset
and attribute is under ``content_sha256`` (scheme 2), a damaged file is
refused in one line within seconds (HDF5 loops forever on some damaged global
heaps; the readers run it in a bounded child, :mod:`gustloads.bounded`), and
no bit flip in the file changes what a reader returns without being detected.
"""

from __future__ import annotations

import struct

import h5py
import numpy as np
import pytest
from hang_guard import hang_guard

from gustloads.errors import ResultsError
from gustloads.jobs import Case, CaseResult, ContinuousGust, DiscreteGust, FlightCondition
from gustloads.postprocess import envelope, store_envelope
from gustloads.results import (
    ResultsWriter,
    _checksum_v1,
    amend,
    content_checksum,
    read_results,
    verify,
)

NAMES = ("WRBM", "nz_cg", "torque")
UNITS = ("N m", "m/s^2", "N m")
PROVENANCE = dict(deck_sha256="d" * 64, deck_text="name: fuzz\ncases: [...]\n",
                  deck_file="/decks/fuzz.yaml", model_name="demo", model_sha256="m" * 64,
                  generated_by="gustloads 0.1.0")

N_FLIPS = 120
"""Bit flips tried by the fuzzer: half in dataset storage, a quarter in the global heaps
(strings), a quarter anywhere in the file."""
HANG_GUARD_S = 120
"""Watchdog of one read of a damaged file: the library bounds every read itself (a child
process with a budget, gustloads.bounded), so this only turns a hang into one failing
test; no speed is asserted."""
FUZZ_SEED = 20261217


def _cases():
    fl = [FlightCondition(mach=0.5, tas_mps=150.0 + 10 * i, density_kgm3=0.9) for i in range(4)]
    cases = []
    for f in fl:
        for h in (30.0, 90.0):
            cases.append(Case(len(cases), f"V{f.tas_mps:.0f}/H{h:.0f}", "builtin:demo", f,
                              DiscreteGust(h, 15.0)))
        cases.append(Case(len(cases), f"V{f.tas_mps:.0f}/vk", "builtin:demo", f,
                          ContinuousGust("von-karman", 762.0, 25.9)))
    return cases


def make_file(path):
    """A finished file with every kind of content: strings, numbers, covariance, a kept
    time history, a failed case with warnings, and a stored /envelope."""
    rng = np.random.default_rng(7)
    cases = _cases()
    ny = len(NAMES)
    with ResultsWriter(path, cases=cases, output_names=NAMES, output_units=UNITS,
                       **PROVENANCE) as w:
        batch = []
        for c in cases:
            if c.index == 4:
                batch.append(CaseResult(4, "failed", error="singular system at 3.1 Hz",
                                        warnings=("extrapolated", "slow")))
            elif c.gust.kind == "discrete":
                hi = rng.uniform(1, 9, ny)
                ts = None
                if c.index == 0:
                    t = np.linspace(0, 2, 64)
                    ts = {"kind": "time", "x": t, "y": np.outer(np.sin(t), hi),
                          "outputs": list(NAMES), "units": list(UNITS)}
                batch.append(CaseResult(c.index, "ok", peak_max=hi, peak_min=-hi,
                                        t_peak_max=rng.uniform(0, 1, ny),
                                        t_peak_min=rng.uniform(0, 1, ny), limit_max=hi,
                                        limit_min=-hi, p_1g=np.zeros(ny), timeseries=ts,
                                        warnings=("w",) if c.index == 1 else ()))
            else:
                rms = rng.uniform(1, 5, ny)
                a = rng.normal(size=(ny, ny))
                batch.append(CaseResult(c.index, "ok", rms=rms, a_bar=rms / 25.9,
                                        n0=rng.uniform(1, 3, ny), limit_max=rms,
                                        limit_min=-rms, p_1g=np.zeros(ny),
                                        covariance=a @ a.T))
        w.write(batch[:5])
        w.write(batch[5:])
    store_envelope(path, envelope(path))


def dump(path) -> dict:
    """Everything a reader can get out of the file, independently of the checksum code."""
    def value(v):
        a = np.asarray(v)
        # bytes, so that NaN compares equal to NaN
        return (a.dtype.str, a.shape, a.tobytes() if a.dtype.kind != "O" else a.tolist())

    out = {}
    with h5py.File(path, "r") as f:
        def one(name, obj):
            out[f"{name}@"] = {k: value(v) for k, v in obj.attrs.items()}
            if isinstance(obj, h5py.Dataset):
                out[name] = value(obj[()])
        one("/", f)
        f.visititems(one)
    return out


def storage_regions(path) -> dict:
    """Byte ranges of the file: dataset storage (contiguous or chunks) and global heaps."""
    regions = {"data": [], "heap": []}
    with h5py.File(path, "r") as f:
        def one(name, obj):
            if not isinstance(obj, h5py.Dataset):
                return
            if obj.chunks is None:
                off = obj.id.get_offset()
                if off is not None and obj.id.get_storage_size():
                    regions["data"].append((off, obj.id.get_storage_size()))
            else:
                for i in range(obj.id.get_num_chunks()):
                    ci = obj.id.get_chunk_info(i)
                    regions["data"].append((ci.byte_offset, ci.size))
        f.visititems(one)
    raw = path.read_bytes()
    i = raw.find(b"GCOL")
    while i >= 0:  # global heap collections: signature, version, reserved, size
        size = struct.unpack("<Q", raw[i + 8:i + 16])[0]
        if 16 < size <= len(raw) - i:
            regions["heap"].append((i + 8, size - 8))
        i = raw.find(b"GCOL", i + 1)
    return regions


@pytest.fixture(scope="module")
def sound(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "sound.h5"
    make_file(path)
    return path


def test_checksum_covers_every_dataset_and_attribute(sound, tmp_path):
    assert verify(sound)[0]
    with h5py.File(sound, "r") as f:
        assert {"envelope", "timeseries", "covariance"} <= set(f)
        assert int(f.attrs["content_sha256_scheme"]) == 2
    edits = {
        "root attribute deck_text": lambda f: f.attrs.__setitem__("deck_text", "name: x\n"),
        "root attribute model_sha256": lambda f: f.attrs.__setitem__("model_sha256", "0" * 64),
        "root attribute generated_by": lambda f: f.attrs.__setitem__("generated_by", "other"),
        "/envelope/max": lambda f: f["envelope/max"].__setitem__(0, 1e9),
        "/envelope/max_case": lambda f: f["envelope/max_case"].__setitem__(0, "made-up case"),
        "/envelope attribute": lambda f: f["envelope"].attrs.__setitem__("source", "made up"),
        "/timeseries/.../y": lambda f: f["timeseries/0000000/y"].__setitem__((3, 1), 7.0),
        "/timeseries attribute id": lambda f: f["timeseries/0000000"].attrs.__setitem__(
            "id", "V160/H30"),
        "a new dataset": lambda f: f.create_dataset("extra", data=[1.0]),
        "a units attribute": lambda f: f["results/rms"].attrs.__setitem__("units", "ft"),
        "/cases/warnings": lambda f: f["cases/warnings"].__setitem__(1, ""),
    }
    for what, edit in edits.items():
        bad = tmp_path / "bad.h5"
        bad.write_bytes(sound.read_bytes())
        with h5py.File(bad, "r+") as f:
            edit(f)
        ok, msg = verify(bad)
        assert not ok and "MISMATCH" in msg, what
        with pytest.raises(ResultsError, match="content checksum mismatch"):
            read_results(bad)


def test_scheme_1_files_stay_readable_and_verifiable(sound, tmp_path):
    old = tmp_path / "old.h5"
    old.write_bytes(sound.read_bytes())
    with h5py.File(old, "r+") as f:  # as the files written before scheme 2
        del f.attrs["content_sha256_scheme"]
        f.attrs["content_sha256"] = _checksum_v1(f)
    ok, msg = verify(old)
    assert ok and "scheme 1" in msg
    assert read_results(old).complete
    with h5py.File(old, "r+") as f:
        f["results/rms"][1, 0] = 0.0
    assert not verify(old)[0]
    with h5py.File(old, "r") as f:
        assert content_checksum(f, 1) != content_checksum(f, 2)
        with pytest.raises(ResultsError, match="unknown content checksum scheme 3"):
            content_checksum(f, 3)


def test_amend_refuses_a_file_that_does_not_verify(sound, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(sound.read_bytes())
    with h5py.File(bad, "r+") as f:
        f["results/peak_max"][0, 0] = 123.0
    before = bad.read_bytes()
    with pytest.raises(ResultsError, match="content checksum mismatch"):
        with amend(bad):
            pass
    assert bad.read_bytes() == before  # no damage is ever sealed in
    good = tmp_path / "good.h5"
    good.write_bytes(sound.read_bytes())
    with pytest.raises(RuntimeError, match="stop"):
        with amend(good) as f:
            f.attrs["note"] = "x"
            raise RuntimeError("stop")
    assert good.read_bytes() == sound.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.h5", "good.h5"]


def test_amend_tells_the_callers_errors_from_a_refused_rename(sound, tmp_path, monkeypatch):
    import errno

    import gustloads.atomic

    p = tmp_path / "r.h5"
    p.write_bytes(sound.read_bytes())
    with pytest.raises(OSError, match="caller's own"):  # passes through, not "cannot update"
        with amend(p):
            raise OSError("the caller's own")

    def full(*_):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(gustloads.atomic.os, "replace", full)
    with pytest.raises(ResultsError, match=r"r\.h5: cannot update the results file .*No space"):
        with amend(p) as f:
            f.attrs["note"] = "x"
    assert p.read_bytes() == sound.read_bytes()
    assert [q.name for q in tmp_path.iterdir()] == ["r.h5"]  # no temporary left


def test_writer_refuses_to_call_a_file_with_pending_cases_complete(tmp_path):
    w = ResultsWriter(tmp_path / "o.h5", cases=_cases(), output_names=NAMES,
                      output_units=UNITS, **PROVENANCE)
    w.write([CaseResult(0, "failed", error="x")])
    with pytest.raises(ResultsError, match="11 of 12 cases were never written"):
        w.finish()
    assert not (tmp_path / "o.h5").exists()
    assert not read_results(tmp_path / "o.h5.partial").complete


def test_a_file_that_says_complete_with_pending_cases_is_refused(sound, tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(sound.read_bytes())
    with h5py.File(bad, "r+") as f:
        f["cases/status"][3] = "pending"
        f.attrs["content_sha256"] = content_checksum(f)  # even with a matching checksum
    with pytest.raises(ResultsError, match="says complete but 1 cases are pending"):
        read_results(bad)


@pytest.mark.slow  # 23 s: in .ci/run's bounded slow part
def test_bit_flip_fuzzer(sound, tmp_path, capsys):
    """Seeded bit flips over a results file: none hangs or escapes as a traceback, every
    flip in dataset storage is detected, and no accepted file reads differently."""
    raw = sound.read_bytes()
    reference = dump(sound)
    regions = storage_regions(sound)
    assert regions["data"] and regions["heap"]
    rng = np.random.default_rng(FUZZ_SEED)

    def pick(where):
        off, size = where[int(rng.integers(len(where)))]
        return off + int(rng.integers(size))

    tally = {"detected": 0, "harmless": 0, "corrupt_accepted": 0, "data_missed": 0}
    for k in range(N_FLIPS):
        kind = "data" if k % 4 < 2 else ("heap" if k % 4 == 2 else "any")
        pos = int(rng.integers(len(raw))) if kind == "any" else pick(regions[kind])
        flipped = bytearray(raw)
        flipped[pos] ^= 1 << int(rng.integers(8))
        path = tmp_path / f"flip{k}.h5"
        path.write_bytes(bytes(flipped))
        try:
            with hang_guard(HANG_GUARD_S, f"flip {k} at byte {pos}"):
                ok, msg = verify(path)
                assert "\n" not in msg
                if ok:
                    read_results(path)
            detected = not ok
        except ResultsError as exc:  # the one-line refusal; anything else fails the test
            assert "\n" not in str(exc) and str(exc).startswith(str(path))
            detected = True
        if detected:
            tally["detected"] += 1
        elif dump(path) == reference:
            tally["harmless"] += 1  # metadata slack: nothing a reader sees changed
        else:
            tally["corrupt_accepted"] += 1
        if kind == "data" and not detected:
            tally["data_missed"] += 1
        path.unlink()
    with capsys.disabled():
        print(f"\nbit flips {N_FLIPS}: detected {tally['detected']}, harmless "
              f"{tally['harmless']}, corrupt accepted {tally['corrupt_accepted']}")
    assert tally["corrupt_accepted"] == 0 and tally["data_missed"] == 0


def test_heap_index_flips_are_refused_within_the_budget(sound, tmp_path):
    """A global-heap object whose index bit flipped made HDF5 spin forever (issue 20)."""
    raw = sound.read_bytes()
    start = raw.find(b"GCOL")
    size = struct.unpack("<Q", raw[start + 8:start + 16])[0]
    p, tried = start + 16, 0
    while p + 16 <= start + size and tried < 12:
        index, = struct.unpack("<H", raw[p:p + 2])
        length, = struct.unpack("<Q", raw[p + 8:p + 16])
        if index == 0:  # the free-space object ends the collection
            break
        flipped = bytearray(raw)
        flipped[p] ^= 1
        path = tmp_path / f"idx{tried}.h5"
        path.write_bytes(bytes(flipped))
        try:
            with hang_guard(HANG_GUARD_S, f"index flip {tried}"):
                ok = verify(path)[0] and read_results(path) is not None
        except ResultsError as exc:
            assert "\n" not in str(exc)
            ok = False
        assert not ok or dump(path) == dump(sound)
        tried += 1
        p += 16 + (length + 7) // 8 * 8
    assert tried == 12


def test_an_ok_case_with_non_finite_loads_is_failed(tmp_path):
    """A discrete case of absurd amplitude was `ok` with NaN in every load (issue 20)."""
    cases = _cases()  # 0, 1, 3, 4 discrete; 2, 5 continuous
    nan = np.full(3, np.nan)
    with ResultsWriter(tmp_path / "o.h5", cases=cases, output_names=NAMES, output_units=UNITS,
                       **PROVENANCE) as w:
        w.write([CaseResult(0, "ok", peak_max=nan, peak_min=nan, limit_max=nan, limit_min=nan),
                 CaseResult(1, "ok", peak_max=np.array([1.0, np.inf, 2.0]),
                            peak_min=-np.ones(3)),
                 # a drifting rigid-body output carries NaN by design, with its warning
                 CaseResult(3, "ok", peak_max=np.array([np.nan, 1.0, 1.0]),
                            peak_min=np.array([np.nan, -1.0, -1.0]),
                            warnings=("rigid-body drift: outputs WRBM grow without bound as "
                                      "f -> 0; their transient peaks are not computed",)),
                 CaseResult(2, "ok", rms=np.array([np.nan, 1.0, 1.0]),
                            warnings=("rigid-body drift: outputs nz_cg have no stationary "
                                      "rms",)),
                 # the other kind's columns are NaN by definition
                 CaseResult(5, "ok", peak_max=nan, rms=np.ones(3), limit_max=np.ones(3))])
        w.write([CaseResult(i, "failed", error="x") for i in (4, *range(6, 12))])
    r = read_results(tmp_path / "o.h5")
    st, err = list(r.cases["status"][:6]), list(r.cases["error"][:6])
    assert st == ["failed", "failed", "failed", "ok", "failed", "ok"]
    assert err[0] == ("non-finite loads (NaN or infinite) in outputs WRBM, nz_cg, torque; no "
                      "load is reported")
    assert err[1].endswith("in outputs nz_cg; no load is reported")
    assert err[2].endswith("in outputs WRBM; no load is reported")  # WRBM is not the drifter
    assert np.isnan(r.results["peak_max"][1]).all() and r.results["peak_max"][3, 1] == 1.0


def test_a_second_writer_or_resume_never_touches_a_running_jobs_files(tmp_path):
    """A concurrent --resume truncated the .partial of a job still running (issue 20): the
    journal rebuild opened it for writing before taking the lock."""
    out = tmp_path / "o.h5"
    w = ResultsWriter(out, cases=_cases(), output_names=NAMES, output_units=UNITS,
                      **PROVENANCE)
    w.write([CaseResult(0, "failed", error="x")])
    w._flush_staged()
    partial = tmp_path / "o.h5.partial"
    before = partial.read_bytes()
    journal = sorted((tmp_path / "o.h5.partial.journal").iterdir())
    rebuild = dict(output_names=NAMES, output_units=UNITS, deck_text=PROVENANCE["deck_text"],
                   deck_file=PROVENANCE["deck_file"], model_name="demo",
                   generated_by="gustloads 0.1.0")
    for attempt in (lambda: ResultsWriter.resume(out, cases=_cases(), deck_sha256="d" * 64,
                                                 model_sha256="m" * 64, rebuild=rebuild),
                    lambda: ResultsWriter.resume(out, cases=_cases(), deck_sha256="d" * 64,
                                                 model_sha256="m" * 64),
                    lambda: ResultsWriter(out, cases=_cases(), output_names=NAMES,
                                          output_units=UNITS, overwrite_partial=True,
                                          **PROVENANCE)):
        with pytest.raises(ResultsError, match=r"o\.h5: another gustloads run is writing it"):
            attempt()
        assert partial.read_bytes() == before
        assert sorted((tmp_path / "o.h5.partial.journal").iterdir()) == journal
    w.write([CaseResult(i, "failed", error="x") for i in range(1, 12)])
    w.finish()
    assert read_results(out).complete
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.h5"]  # the lock file is gone
    # the lock is free again: a new run on the same output may start
    w2 = ResultsWriter(out, cases=_cases(), output_names=NAMES, output_units=UNITS,
                       **PROVENANCE)
    w2.abort()
