"""The generator's modules keep away from the BLAS calls whose rounding depends on the CPU.

A 1-D ``np.dot`` / ``np.vdot`` / ``np.inner`` and ``np.linalg.norm`` without ``axis`` go to OpenBLAS
``ddot``, whose kernel (SkylakeX or Haswell) rounds differently (ccnord_usd/fixed_order.py); scene
geometry uses ``fixed_order`` instead. This test reads the modules' syntax trees, so a new call of
that kind in the generator fails here, on any machine, before it changes bytes on another CPU.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "ccnord_usd"
GENERATOR_MODULES = sorted((PACKAGE / "scene").glob("*.py")) + sorted((PACKAGE / "usd").glob("*.py")) + [
    PACKAGE / "illuminants" / "catalogue.py", PACKAGE / "illuminants" / "offctc.py", PACKAGE / "dataset.py"]
BLAS_DOTS = {"dot", "vdot", "inner"}


def blas_dependent_calls(source: str) -> list[tuple[int, str]]:
    """(line, call) of every ``np.dot``-like call and every ``np.linalg.norm`` without ``axis`` in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Attribute) and f.attr in BLAS_DOTS and isinstance(f.value, ast.Name) and f.value.id in {"np", "numpy"}:
            found.append((node.lineno, f"np.{f.attr}"))
        if isinstance(f, ast.Attribute) and f.attr == "dot" and not (isinstance(f.value, ast.Name) and f.value.id in {"np", "numpy", "fixed_order"}):
            found.append((node.lineno, ".dot method"))
        if isinstance(f, ast.Attribute) and f.attr == "norm" and isinstance(f.value, ast.Attribute) and f.value.attr == "linalg":
            if not any(k.arg == "axis" for k in node.keywords) and len(node.args) < 3:
                found.append((node.lineno, "np.linalg.norm without axis"))
    return found


@pytest.mark.parametrize("module", GENERATOR_MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_cpu_dependent_blas_call_in_the_generator(module: Path) -> None:
    assert blas_dependent_calls(module.read_text(encoding="utf-8")) == []


def test_the_check_finds_each_kind() -> None:
    src = "import numpy as np\na = np.dot(x, y)\nb = np.linalg.norm(v)\nc = np.linalg.norm(v, axis=1)\nd = x.dot(y)\ne = fixed_order.dot(x, y)\n"
    assert blas_dependent_calls(src) == [(2, "np.dot"), (3, "np.linalg.norm without axis"), (5, ".dot method")]
