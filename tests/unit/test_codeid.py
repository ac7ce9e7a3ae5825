"""The code digest (gustloads.codeid): which source files count, and that any change shows."""

import shutil
from pathlib import Path

from gustloads import codeid


def _tree(root: Path) -> Path:
    (root / "pkg" / "sub").mkdir(parents=True)
    (root / "pkg" / "a.py").write_text("x = 1\n")
    (root / "pkg" / "sub" / "b.py").write_text("y = 2\n")
    return root / "pkg"


def test_the_digest_follows_every_python_file_and_nothing_else(tmp_path):
    pkg = _tree(tmp_path / "one")
    ref = codeid.tree_sha256(pkg)
    assert len(ref) == 64
    copy = tmp_path / "two" / "pkg"
    shutil.copytree(pkg, copy)
    assert codeid.tree_sha256(copy) == ref  # the place of the tree does not count
    (copy / "data.h5").write_bytes(b"\0" * 10)
    (copy / "__pycache__").mkdir()
    (copy / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\1" * 10)
    assert codeid.tree_sha256(copy) == ref  # data and bytecode do not count
    (copy / "a.py").write_text("x = 2\n")
    edited = codeid.tree_sha256(copy)
    assert edited != ref
    (copy / "a.py").write_text("x = 1\n")
    assert codeid.tree_sha256(copy) == ref
    (copy / "sub" / "b.py").rename(copy / "sub" / "c.py")
    assert codeid.tree_sha256(copy) not in (ref, edited)  # a rename
    (copy / "sub" / "c.py").rename(copy / "sub" / "b.py")
    (copy / "new.py").write_text("")
    assert codeid.tree_sha256(copy) != ref  # an added (empty) file


def test_two_files_cannot_pass_for_one(tmp_path):
    """Lengths are hashed: the bytes moved from one file's end to the next's start differ."""
    a, b = tmp_path / "a", tmp_path / "b"
    for root, (x, y) in ((a, ("ab", "c")), (b, ("a", "bc"))):
        root.mkdir()
        (root / "m1.py").write_text(x)
        (root / "m2.py").write_text(y)
    assert codeid.tree_sha256(a) != codeid.tree_sha256(b)


def test_this_process_digest_is_its_packages(tmp_path):
    assert codeid.code_sha256() == codeid.tree_sha256(Path(codeid.__file__).resolve().parent)
