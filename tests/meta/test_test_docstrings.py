"""Every test says what it checks: each test function under ``tests/`` (a ``test*`` function in a ``test_*.py``
file, nested ones included) has a non-empty docstring, read with ``ast`` so that no test module is imported."""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]


def test_every_test_function_has_a_docstring():
    """Walking every ``tests/**/test_*.py`` with ``ast``, no function or async function whose name starts with
    ``test`` lacks a docstring or has one that is only whitespace; the message lists each offender as
    ``path:line:name``."""
    files = sorted(TESTS.rglob("test_*.py"))
    assert files
    offenders = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if (isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("test")
                    and not (ast.get_docstring(node) or "").strip()):
                offenders.append(f"{path.relative_to(TESTS.parent)}:{node.lineno}:{node.name}")
    assert not offenders, f"{len(offenders)} test functions without a docstring:\n" + "\n".join(offenders)
