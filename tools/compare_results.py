"""Run every deck of decks/ (and a few method variants) and compare the files bit for bit.

A refactoring check, not a test: the outputs of one version of gustloads are
produced once as a reference, the outputs of another are produced and compared
with them. HDF5 files are compared dataset by dataset (dtype, shape, bytes,
NaN patterns included) and attribute by attribute; only the attributes that
name when and by what a file was made, and its checksum, are ignored
(:data:`IGNORED_ATTRS`), ``deck_file`` is compared by its base name (the
variants live in the output folder), and other text attributes (the inputs'
record) with the folder and source-tree names replaced as for text outputs.
Differing float datasets are reported with their largest difference, also
relative to the reference's largest magnitude along the last (output) axis.
Text outputs (``expand``, ``validate``, ``envelope``,
``info``, ``export-ss``) are compared line by line, with each output folder's
name replaced by ``<OUT>`` and the source tree whose decks/ were run (recorded
in the folder's hidden ``.root``) by ``<ROOT>``; ``.npz`` state-space exports
array by array.

Usage (the gustloads that is imported is the one on PYTHONPATH)::

    python tools/compare_results.py produce /tmp/ref      # with the old code
    python tools/compare_results.py produce /tmp/new      # with the new code
    python tools/compare_results.py compare /tmp/ref /tmp/new

or ``make compare REF=/tmp/ref`` for the last two steps. Exit status 0 when
everything is identical, 1 when anything differs.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
DECKS = ROOT / "decks"

IGNORED_ATTRS = frozenset({"created", "generated_by", "code_sha256", "content_sha256"})
"""Root attributes that say when and by which version a file was written, and the file's
checksum (it covers the datasets and attributes compared here one by one)."""
BASENAME_ATTRS = frozenset({"deck_file"})
"""Attributes holding an absolute path: compared by base name."""

VARIANTS = {
    # name: (deck stem, solver overrides, extra run options)
    "typical_section_ss": ("typical_section", {"method": "state-space",
                                               "continuous": "lyapunov"}, ["--keep-time", "*"]),
    "typical_section_hybrid": ("typical_section", {"method": "hybrid"}, ["--keep-time", "*"]),
    "typical_section_keep": ("typical_section", {}, ["--keep-time", "*"]),
    "gta_discrete_keep": ("gta_discrete", {}, ["--keep-time", "*-ol-*",
                                               "--keep-output", "wingtip_acc"]),
    "gta_discrete_ss": ("gta_discrete", {"method": "state-space"}, []),
    "gta_continuous_lyap": ("gta_continuous", {"continuous": "lyapunov"}, []),
}
"""Method variants of the decks, written into the output folder before they are run."""

EXPORT_SS = ("typical_section", "gta_discrete")
"""Decks whose first case is exported by ``model export-ss`` (.npz)."""


def _gustloads(*args, out: Path, log: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", "from gustloads.cli import main; main()", *map(str, args)]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=out)
    (out / f"{log}.stdout").write_text(p.stdout)
    (out / f"{log}.rc").write_text(f"{p.returncode}\n")
    return p


def runnable_decks() -> list[Path]:
    """The decks of decks/ that are complete decks (include fragments have no gusts)."""
    out = []
    for path in sorted(DECKS.glob("*.yaml")):
        root = yaml.safe_load(path.read_text())
        if isinstance(root, dict) and "gusts" in root:
            out.append(path)
    return out


def _variant(out: Path, name: str, stem: str, solver: dict) -> Path:
    src = DECKS / f"{stem}.yaml"
    root = yaml.safe_load(src.read_text())
    root["solver"] = {**root.get("solver", {}), **solver}
    path = out / "variants" / f"{name}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    for inc in ([root["include"]] if isinstance(root.get("include"), str)
                else root.get("include", [])):
        dst = path.parent / inc  # beside the variant, as in decks/ (include/ since issue 15)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(DECKS / inc, dst)
    path.write_text(yaml.safe_dump(root, sort_keys=False))
    return path


def produce(out: Path) -> int:
    """Write every output into ``out`` (created; must be empty or absent)."""
    import gustloads

    out.mkdir(parents=True, exist_ok=True)
    (out / ".root").write_text(str(ROOT))  # validate prints deck paths: compared as <ROOT>
    print(f"gustloads from {Path(gustloads.__file__).parent}", flush=True)
    runs = [(p.stem, p, []) for p in runnable_decks()]
    runs.append(("typical_section_j2", DECKS / "typical_section.yaml", ["-j", "2"]))
    for name, (stem, solver, extra) in VARIANTS.items():
        runs.append((name, _variant(out, name, stem, solver), extra))
    bad = 0
    for name, deck, extra in runs:
        t0 = time.monotonic()
        h5 = out / f"{name}.h5"
        p = _gustloads("run", deck, "-o", h5, "-q", "--overwrite", *extra,
                       out=out, log=f"{name}.run")
        print(f"  run {name}: exit {p.returncode}, {time.monotonic() - t0:.1f} s", flush=True)
        if p.returncode not in (0, 3):
            bad += 1
            print(p.stderr, file=sys.stderr)
            continue
        env = out / f"{name}.envelope.h5"
        shutil.copyfile(h5, env)
        for args, log in ((("envelope", env, "--csv", out / f"{name}.envelope.csv"), "envelope"),
                          (("validate", deck), "validate"),
                          (("expand", deck, "--format", "csv"), "expand")):
            q = _gustloads(*args, out=out, log=f"{name}.{log}")
            if q.returncode != 0:
                bad += 1
                print(f"  {log} {name}: exit {q.returncode}: {q.stderr.strip()}", flush=True)
    for stem in EXPORT_SS:
        p = _gustloads("model", "export-ss", DECKS / f"{stem}.yaml", "-o",
                       out / f"{stem}.ss.npz", "--overwrite", out=out, log=f"{stem}.export-ss")
        print(f"  export-ss {stem}: exit {p.returncode}", flush=True)
        bad += p.returncode != 0
    for ref in ("builtin:typical-section", "builtin:gta"):
        bad += _gustloads("info", ref, out=out, log=f"info_{ref.split(':')[1]}").returncode != 0
    return 1 if bad else 0


def _placeless(folder: Path):
    """A function replacing the output folder's name by <OUT> and the source tree whose
    decks/ were run by <ROOT> in a text: neither is a difference between two versions."""
    root = folder / ".root"
    root_text = root.read_text() if root.exists() else None

    def placeless(t: str) -> str:
        if root_text:
            t = t.replace(root_text, "<ROOT>")
        return t.replace(str(folder), "<OUT>")
    return placeless


def _attrs_differ(where: str, a, b, placeless=None) -> list[str]:
    msgs = []
    keys = set(a) | set(b)
    for k in sorted(keys):
        if k in IGNORED_ATTRS:
            continue
        if k not in a or k not in b:
            msgs.append(f"{where}@{k}: only in {'new' if k in b else 'reference'}")
            continue
        va, vb = a[k], b[k]
        if k in BASENAME_ATTRS:
            va, vb = os.path.basename(str(va)), os.path.basename(str(vb))
        elif isinstance(va, str) and isinstance(vb, str) and placeless:
            va, vb = placeless[0](va), placeless[1](vb)
        if not _same_value(va, vb):
            msgs.append(f"{where}@{k}: {_short(va)} != {_short(vb)}")
    return msgs


def _short(v, n=60) -> str:
    s = repr(v)
    return s if len(s) <= n else s[:n] + "..."


def _same_value(va, vb) -> bool:
    if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
        return _same_array(np.asarray(va), np.asarray(vb))
    if isinstance(va, float | np.floating) and isinstance(vb, float | np.floating):
        return np.float64(va).tobytes() == np.float64(vb).tobytes()
    return type(va) is type(vb) and va == vb


def _same_array(a: np.ndarray, b: np.ndarray) -> bool:
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    if a.dtype.kind == "O":
        return all(x == y for x, y in zip(a.ravel().tolist(), b.ravel().tolist()))
    return np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


def _deviation(a: np.ndarray, b: np.ndarray) -> str:
    """How far two float arrays of one shape differ: the largest difference, absolute and
    relative to the reference's largest magnitude along the last axis (the outputs of
    /results and /correlated: each output judged by its own peak, as a rounding move is)."""
    if a.shape != b.shape or a.dtype.kind not in "fc" or b.dtype.kind not in "fc" or not a.size:
        return ""
    with np.errstate(invalid="ignore"):
        d = np.abs(a - b)
        fa = np.where(np.isfinite(a), np.abs(a), 0.0)
        scale = fa.reshape(-1, a.shape[-1]).max(axis=0) if a.ndim else fa
        rel = np.where(np.isfinite(d) & (scale > 0), d / np.where(scale > 0, scale, 1.0), 0.0)
    same_nan = np.array_equal(np.isnan(a), np.isnan(b))
    big = float(np.max(np.where(np.isfinite(d), d, 0.0)))
    return (f"; max |diff| {big:.3g}, {float(np.max(rel)):.2g} of the output's max |ref|"
            f"{'' if same_nan else '; NaN patterns differ'}")


def compare_h5(pa: Path, pb: Path) -> list[str]:
    """Every difference between two HDF5 files, bit for bit (see the module docstring)."""
    msgs: list[str] = []
    placeless = (_placeless(pa.parent), _placeless(pb.parent))
    with h5py.File(pa, "r") as fa, h5py.File(pb, "r") as fb:
        def walk(ga, gb, where):
            msgs.extend(_attrs_differ(where or "/", ga.attrs, gb.attrs, placeless))
            if isinstance(ga, h5py.Dataset) or isinstance(gb, h5py.Dataset):
                if not (isinstance(ga, h5py.Dataset) and isinstance(gb, h5py.Dataset)):
                    msgs.append(f"{where}: dataset in one file, group in the other")
                else:
                    da = ga[()] if ga.shape else np.asarray(ga[()])
                    db = gb[()] if gb.shape else np.asarray(gb[()])
                    if not _same_array(da, db):
                        msgs.append(f"{where}: data differ ({ga.dtype}{ga.shape} vs "
                                    f"{gb.dtype}{gb.shape}{_deviation(da, db)})")
                return
            for name in sorted(set(ga) | set(gb)):
                if name not in ga or name not in gb:
                    msgs.append(f"{where}/{name}: only in {'new' if name in gb else 'reference'}")
                    continue
                walk(ga[name], gb[name], f"{where}/{name}")

        walk(fa, fb, "")
    return msgs


def compare_npz(pa: Path, pb: Path) -> list[str]:
    a, b = np.load(pa, allow_pickle=False), np.load(pb, allow_pickle=False)
    msgs = [f"{k}: only in one file" for k in sorted(set(a.files) ^ set(b.files))]
    msgs += [f"{k}: data differ" for k in sorted(set(a.files) & set(b.files))
             if not _same_array(a[k], b[k])]
    return msgs


def compare(ref: Path, new: Path) -> int:
    """Compare two output folders; print one line per file and the differences."""
    names = sorted({p.name for p in ref.iterdir() if p.is_file() and p.name[0] != "."}
                   | {p.name for p in new.iterdir() if p.is_file() and p.name[0] != "."})

    def text(folder: Path, path: Path) -> list[str]:
        return _placeless(folder)(path.read_text()).splitlines()

    n_diff = n_same = 0
    for name in names:
        pa, pb = ref / name, new / name
        if not pa.exists() or not pb.exists():
            msgs = [f"only in {'new' if pb.exists() else 'reference'}"]
        elif name.endswith(".h5"):
            msgs = compare_h5(pa, pb)
        elif name.endswith(".npz"):
            msgs = compare_npz(pa, pb)
        else:
            # the output folders' own names are not a difference
            ta, tb = text(ref, pa), text(new, pb)
            msgs = [] if ta == tb else [
                f"line {i + 1}: {_short(x)} != {_short(y)}"
                for i, (x, y) in enumerate(zip(ta + [""] * len(tb), tb + [""] * len(ta)))
                if x != y][:5]
        if msgs:
            n_diff += 1
            print(f"DIFFERENT {name}")
            for m in msgs[:20]:
                print(f"    {m}")
        else:
            n_same += 1
            print(f"identical {name}")
    print(f"{n_same} identical, {n_diff} different "
          f"(ignored attributes: {', '.join(sorted(IGNORED_ATTRS))}; "
          f"{', '.join(sorted(BASENAME_ATTRS))} by base name)")
    return 1 if n_diff else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("produce", help="run every deck, write outputs into OUT")
    p.add_argument("out", type=Path)
    c = sub.add_parser("compare", help="compare two output folders")
    c.add_argument("ref", type=Path)
    c.add_argument("new", type=Path)
    args = ap.parse_args(argv)
    if args.cmd == "produce":
        return produce(args.out)
    return compare(args.ref, args.new)


if __name__ == "__main__":
    sys.exit(main())
