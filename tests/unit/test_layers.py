"""Layering guards: the numerical core is pure, and its system interface is one Protocol."""

from __future__ import annotations

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

from gustloads.builtin import load_builtin
from gustloads.control import Actuator, ClosedLoopSystem, ControlLaw, StateSpace, assemble
from gustloads.solver import FirstOrderSystem, open_loop_plant
from gustloads.system import AeroelasticSystem

PACKAGE = Path(__file__).resolve().parents[2] / "gustloads"
CORE = ("solver", "aero", "control", "statespace", "rfa", "stats", "gusts", "system", "rigid",
        "correlated", "model", "jobs", "atmosphere", "cs25", "directions", "modal", "special",
        "buffers")
"""The numerical core: modules that do no file or process IO (docs/architecture.md)."""
FORBIDDEN = ("click", "yaml", "h5py", "multiprocessing")


@pytest.mark.parametrize("module", CORE)
def test_core_module_imports_no_io_library(module):
    # a fresh interpreter: what this test process has imported already does not count
    code = (f"import sys, gustloads.{module}; "
            f"print(','.join(m for m in {FORBIDDEN!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "", f"gustloads.{module} imports {out}"


@pytest.mark.parametrize("module", CORE)
def test_core_imports_gustloads_at_module_level_only(module):
    """A function-local import of another gustloads module hides a cycle; none in the core."""
    path = PACKAGE / f"{module}.py"
    tree = ast.parse((path if path.exists() else PACKAGE / module / "__init__.py").read_text())
    local = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for sub in ast.walk(node):
                if isinstance(sub, ast.ImportFrom) and (sub.module or "").startswith("gustloads"):
                    local.append(f"{node.name}: from {sub.module}")
    assert not local, local


def _law():
    act = {"surfaces": ("flap",), "num": (1e6,), "den": (1.0, 300.0, 3e4, 1e6)}
    return ControlLaw(name="k", actuators=(Actuator(name="a", **act),), sensors=("plunge_acc",),
                      controller=StateSpace.gain([[1e-3]]))


def test_open_and_closed_loop_systems_implement_the_protocol():
    model = load_builtin("typical-section-flap")
    plant = open_loop_plant(model)
    closed = assemble(model, _law())
    assert isinstance(plant, AeroelasticSystem) and isinstance(closed, AeroelasticSystem)
    for cls in (FirstOrderSystem, ClosedLoopSystem):
        for name in ("assemble_matrices", "reduced", "xi_delta"):
            want = list(inspect.signature(getattr(AeroelasticSystem, name)).parameters)
            got = list(inspect.signature(getattr(cls, name)).parameters)
            assert got == want, (cls.__name__, name)
