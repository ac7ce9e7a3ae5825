"""`gustloads model build-fe`: refusals are one line, exit 2, nothing written or overwritten."""

import subprocess
import sys
from pathlib import Path

import yaml

DC3 = Path(__file__).resolve().parents[2] / "examples" / "dc3"


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "gustloads.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def dc3_spec(tmp_path, **changes) -> Path:
    """The DC3 spec with absolute paths, written into tmp_path, with dotted-key changes."""
    d = yaml.safe_load((DC3 / "dc3.yaml").read_text())
    ab = lambda p: str(DC3 / p)  # noqa: E731
    d["structure"]["bdf"] = ab(d["structure"]["bdf"])
    d["structure"]["mass_cases"] = {k: ab(v) for k, v in d["structure"]["mass_cases"].items()}
    d["structure"]["uset"] = ab(d["structure"]["uset"])
    d["aero"]["bdf"] = [ab(p) for p in d["aero"]["bdf"]]
    d["splines"]["bdf"] = ab(d["splines"]["bdf"])
    d["monitors"]["bdf"] = ab(d["monitors"]["bdf"])
    for key, value in changes.items():
        cur = d
        *head, last = key.split("__")
        for h in head:
            cur = cur[h]
        cur[last] = value
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    return p


def test_unknown_spec_key_names_file_line_and_key(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("reference_length: 1.0\naero:\n  kk: [0.0]\n")
    r = _cli("model", "build-fe", p, "-o", tmp_path / "m.h5")
    assert r.returncode == 2
    assert r.stderr.strip().startswith(f"error: {p}:3, key 'aero.kk': unknown key 'kk'")
    assert "Traceback" not in r.stderr and not (tmp_path / "m.h5").exists()


def test_existing_output_is_not_overwritten(tmp_path):
    out = tmp_path / "m.h5"
    out.write_bytes(b"keep")
    r = _cli("model", "build-fe", DC3 / "dc3.yaml", "-o", out)
    assert r.returncode == 2 and "exists; pass --overwrite" in r.stderr
    assert out.read_bytes() == b"keep"


def test_unsupported_card_in_the_spec_files_is_refused_with_file_line(tmp_path):
    bad = tmp_path / "extra.bdf"
    bad.write_text("$ a card build-fe does not read\nMPC,1,2,3,1.0\n")
    p = dc3_spec(tmp_path)
    d = yaml.safe_load(p.read_text())
    d["aero"]["bdf"].append(str(bad))
    p.write_text(yaml.safe_dump(d, sort_keys=False))
    r = _cli("model", "build-fe", p, "-o", tmp_path / "m.h5")
    assert r.returncode == 2
    assert f"{bad}:2: unsupported card 'MPC'" in r.stderr
    assert not (tmp_path / "m.h5").exists()


def test_wrong_reference_frequency_refuses_the_build(tmp_path):
    d = yaml.safe_load((DC3 / "dc3.yaml").read_text())
    ref = list(d["modes"]["reference_hz"])
    ref[3] *= 1.001
    p = dc3_spec(tmp_path, modes__reference_hz=ref)
    r = _cli("model", "build-fe", p, "-o", tmp_path / "m.h5")
    assert r.returncode == 2
    assert "key 'modes.reference_hz': elastic mode 4: 7.881592 Hz computed, 7.889474 Hz" \
        in r.stderr
    assert not (tmp_path / "m.h5").exists()


def test_box_without_spline_is_refused(tmp_path):
    d = yaml.safe_load((DC3 / "dc3.yaml").read_text())
    p = dc3_spec(tmp_path, splines__list=d["splines"]["list"][1:])  # no fin spline
    r = _cli("model", "build-fe", p, "-o", tmp_path / "m.h5")
    assert r.returncode == 2
    assert "splines: 60 boxes have no spline (first: box 3321001 of CAERO1 3321001)" in r.stderr
