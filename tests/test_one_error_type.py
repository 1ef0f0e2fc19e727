"""Issue 11 acceptance: every bad input in the test suite raises ``irslc.InvalidInputError``.

The tests that feed bad input assert ``InvalidInputError`` (or its subclass ``InvalidTypeError``),
so a check that falls back to a plain ``ValueError`` or ``TypeError`` fails them. This test keeps
it so: it reads every ``tests/test_*.py`` and fails on a ``pytest.raises`` or ``except`` of a
builtin error that ``InvalidInputError`` would also satisfy (``ValueError``, ``TypeError``) or
that a bad argument should never raise (``AttributeError``, ``KeyError``, ``IndexError``),
unless the place is listed below with the reason it is not about an argument of irslc.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import irslc

TESTS = Path(__file__).parent
WEAK = {"ValueError", "TypeError", "AttributeError", "KeyError", "IndexError"}

# (file, test function, error): places where the builtin error is the point, with the reason
ALLOWED = {
    # assigning to a frozen dataclass, and writing into a read-only NumPy array: no argument
    ("test_allocate.py", "test_results_are_frozen", "AttributeError"),
    ("test_allocate.py", "test_results_are_frozen", "ValueError"),
    # json.loads of a manifest another process may be writing, not irslc input
    ("test_study.py", "_wait_for_chunks", "ValueError"),
    ("test_study.py", "_wait_for_chunks", "KeyError"),
}


def _names(node: ast.expr | None) -> list[str]:
    """The exception class names in a ``pytest.raises`` argument or an ``except`` clause."""
    if node is None:
        return []
    if isinstance(node, ast.Tuple):
        return [n for e in node.elts for n in _names(e)]
    if isinstance(node, ast.Name):
        return [node.id]
    if isinstance(node, ast.Attribute):
        return [node.attr]
    return []


def _is_raises(call: ast.Call) -> bool:
    f = call.func
    return (isinstance(f, ast.Attribute) and f.attr == "raises") or (
        isinstance(f, ast.Name) and f.id == "raises"
    )


def weak_catches(path: Path) -> list[tuple[str, str, str, int]]:
    """(file, enclosing function, error, line) of each weak catch in one test module."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Call) and _is_raises(node) and node.args:
                caught = _names(node.args[0])
            elif isinstance(node, ast.ExceptHandler):
                caught = _names(node.type)
            else:
                continue
            out += [(path.name, fn.name, n, node.lineno) for n in caught if n in WEAK]
    return out


def test_the_error_classes():
    assert issubclass(irslc.InvalidInputError, ValueError)
    assert issubclass(irslc.InvalidTypeError, irslc.InvalidInputError)
    assert issubclass(irslc.InvalidTypeError, TypeError)


def test_the_check_finds_a_weak_catch(tmp_path):
    f = tmp_path / "test_x.py"
    f.write_text(
        "import pytest\n"
        "def test_a():\n"
        "    with pytest.raises((ValueError, KeyError)):\n"
        "        pass\n"
        "    try:\n"
        "        pass\n"
        "    except TypeError:\n"
        "        pass\n"
        "    with pytest.raises(irslc.InvalidInputError):\n"
        "        pass\n"
    )
    assert sorted((line, e) for _, _, e, line in weak_catches(f)) == [
        (3, "KeyError"),
        (3, "ValueError"),
        (7, "TypeError"),
    ]


@pytest.mark.parametrize("path", sorted(TESTS.glob("test_*.py")), ids=lambda p: p.name)
def test_bad_input_is_asserted_as_invalid_input_error(path):
    weak = [w for w in weak_catches(path) if w[:3] not in ALLOWED]
    assert not weak, (
        "assert irslc.InvalidInputError (or InvalidTypeError) for bad input, or list the place "
        f"in ALLOWED with its reason: {weak}"
    )
