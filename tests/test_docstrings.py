"""Every public docstring is numpydoc (issue 13 item 2), checked with ``numpydoc.validate``.

For every function in ``irslc.__all__``, every public (no leading underscore) function and class
defined in a public module of ``irslc`` (the modules ``pkgutil.iter_modules`` finds, each object
kept only in the module whose ``__module__`` it names), and every public method and property of
those classes:
a docstring (GL08), a one-line summary that ends with a period (SS01, SS03, SS06), every
parameter of the signature documented with a description and nothing else (PR01, PR02, PR07),
and a ``Returns`` section with a description when the function returns a value (RT01, RT03).
For every class: the same summary checks, and for the result dataclasses every field in the
``Attributes`` section (numpydoc would flag the dataclass fields as undocumented ``__init__``
parameters, PR01, so classes are checked against ``dataclasses.fields`` instead).

Nothing is excluded: numpydoc reads the two exception classes of the compiled core
(``InvalidInputError``, ``InvalidTypeError``, pyo3 classes) like the Python ones.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import types

import pytest

# numpydoc is in the ``test`` extra: a missing one fails the import rather than skipping
from numpydoc.docscrape import NumpyDocString
from numpydoc.validate import validate

import irslc

# public names outside ``irslc.__all__`` that docs/model.md names as API (§4, §6.1)
EXTRA = ("irslc.planning.plan_allocation", "irslc.planning.Plan", "irslc.localization.fit_state")
CHECKED = ("GL08", "SS01", "SS03", "SS06", "PR01", "PR02", "PR07", "RT01", "RT03")
CLASS_CHECKED = ("GL08", "SS01", "SS03", "SS06")


def _module_public(module: types.ModuleType) -> list[tuple[str, object]]:
    """(qualified name, object) of the public functions and classes that ``module`` defines."""
    return [
        (f"{module.__name__}.{n}", obj)
        for n, obj in vars(module).items()
        if not n.startswith("_")
        and (inspect.isfunction(obj) or inspect.isclass(obj))
        and getattr(obj, "__module__", None) == module.__name__
    ]


def _modules() -> list[types.ModuleType]:
    """The public modules of irslc (no leading underscore; ``irslc._core`` and ``_util`` out)."""
    return [
        importlib.import_module(f"irslc.{m.name}")
        for m in pkgutil.iter_modules(irslc.__path__)
        if not m.name.startswith("_")
    ]


def _public() -> list[tuple[str, object]]:
    """(qualified name, object) of every public function and class checked here, each once."""
    out = [(f"irslc.{n}", getattr(irslc, n)) for n in irslc.__all__]
    for q in EXTRA:
        module, name = q.rsplit(".", 1)
        out.append((q, getattr(importlib.import_module(module), name)))
    seen = {id(obj) for _, obj in out}
    for module in _modules():
        for q, obj in _module_public(module):
            if id(obj) not in seen:  # re-exported in irslc.__all__: checked under that name
                seen.add(id(obj))
                out.append((q, obj))
    return out


def _classes() -> list[str]:
    return [q for q, obj in _public() if inspect.isclass(obj)]


def _dataclasses() -> list[str]:
    return [q for q, obj in _public() if inspect.isclass(obj) and dataclasses.is_dataclass(obj)]


def _callables() -> list[str]:
    """The qualified names of the public functions, methods and properties."""
    names = []
    for q, obj in _public():
        if not inspect.isclass(obj):
            names.append(q)
            continue
        fields = set()
        if dataclasses.is_dataclass(obj):  # a field's class attribute is its default value
            fields = {f.name for f in dataclasses.fields(obj)}
        for m, v in vars(obj).items():
            if m.startswith("_") or m in fields:
                continue
            if isinstance(v, (property, classmethod, staticmethod)) or inspect.isfunction(v):
                names.append(f"{q}.{m}")
    return names


def _errors(qualname: str, codes: tuple[str, ...]) -> list[str]:
    return [f"{c}: {msg}" for c, msg in validate(qualname)["errors"] if c in codes]


def attribute_names(doc: str) -> set[str]:
    """The names an ``Attributes`` (or ``Parameters``) section documents (``a, b : …`` is two)."""
    parsed = NumpyDocString(doc)
    names: set[str] = set()
    for section in ("Attributes", "Parameters"):
        for item in parsed[section]:
            names.update(part.strip() for part in item.name.split(","))
    return names


def test_the_walk_finds_the_api():
    # a guard against a walk that silently checks nothing
    names = _callables()
    assert len(names) > 60
    for expected in ("irslc.locate", "irslc.Scenario.replace", "irslc.Sweep.to_frame"):
        assert expected in names
    assert "irslc.Sweep" in _dataclasses() and "irslc.Tracker" in _dataclasses()
    assert "irslc.Scenario.n_tx" not in names  # a field, checked in the class's Attributes
    # the module walk: functions and classes outside irslc.__all__, and their methods
    for expected in (
        "irslc.geometry.steering",
        "irslc.tracking.plan_robust",
        "irslc.cli.build_parser",
        "irslc.study.connect",
    ):
        assert expected in names
    assert "irslc.tracking.Fix" in _dataclasses() and "irslc.study.StudyError" in _classes()
    modules = {m.__name__ for m in _modules()}
    assert {"irslc.cli", "irslc.study", "irslc.tracking", "irslc.trajectory"} <= modules
    assert not any(m.rsplit(".", 1)[1].startswith("_") for m in modules)


def test_module_public_keeps_only_what_the_module_defines():
    mod = types.ModuleType("fake")
    exec(
        "from math import sqrt\n"
        "def f():\n    pass\n"
        "def _g():\n    pass\n"
        "class C:\n    pass\n"
        "x = 1\n",
        vars(mod),
    )
    assert [q for q, _ in _module_public(mod)] == ["fake.f", "fake.C"]


@pytest.mark.parametrize("qualname", _callables())
def test_function_docstring_is_numpydoc(qualname):
    errors = _errors(qualname, CHECKED)
    assert not errors, f"{qualname}:\n  " + "\n  ".join(errors)


@pytest.mark.parametrize("qualname", _classes())
def test_class_docstring_is_numpydoc(qualname):
    errors = _errors(qualname, CLASS_CHECKED)
    assert not errors, f"{qualname}:\n  " + "\n  ".join(errors)


@pytest.mark.parametrize("qualname", _dataclasses())
def test_every_dataclass_field_is_documented(qualname):
    cls = dict(_public())[qualname]
    documented = attribute_names(inspect.getdoc(cls) or "")
    missing = [
        f.name
        for f in dataclasses.fields(cls)
        if not f.name.startswith("_") and f.name not in documented
    ]
    assert not missing, f"{qualname}: fields not in its Attributes section: {missing}"


def test_attribute_names_reads_grouped_entries():
    doc = "Summary.\n\nAttributes\n----------\na, b : float\n    Two.\nc : int\n    One.\n"
    assert attribute_names(doc) == {"a", "b", "c"}
    assert attribute_names("Summary.\n") == set()
