"""The Sphinx site (issue 13 item 2): every public name has a docstring and a page of the API
reference; the site itself is built with ``sphinx-build -W`` and the docstring examples run as
doctests in ``.ci/run`` (not here: a build takes a minute)."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
import tomllib

import irslc

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / "docs" / "api"


def _documented_modules() -> set[str]:
    mods = set()
    for page in API.glob("*.rst"):
        for line in page.read_text(encoding="utf-8").splitlines():
            if line.startswith(".. automodule:: "):
                mods.add(line.split()[-1])
    return mods


@pytest.mark.parametrize("name", irslc.__all__)
def test_every_public_name_has_a_docstring_and_an_api_page(name):
    obj = getattr(irslc, name)
    assert inspect.getdoc(obj), f"irslc.{name} has no docstring"
    if name in ("InvalidInputError", "InvalidTypeError"):
        assert f".. autoexception:: irslc.{name}" in (API / "index.rst").read_text()
        return
    assert obj.__module__ in _documented_modules(), f"no docs/api page for {obj.__module__}"


def test_every_api_page_is_in_the_toctree():
    index = (API / "index.rst").read_text(encoding="utf-8").splitlines()
    pages = {p.stem for p in API.glob("*.rst")} - {"index"}
    assert pages == {line.strip() for line in index if line.strip() in pages}


def test_docs_extra_has_what_conf_py_loads():
    with open(ROOT / "pyproject.toml", "rb") as fh:
        docs = tomllib.load(fh)["project"]["optional-dependencies"]["docs"]
    names = {d.split(">")[0].split("=")[0].strip() for d in docs}
    conf = (ROOT / "docs" / "conf.py").read_text(encoding="utf-8")
    assert {"sphinx", "numpydoc", "myst-parser"} <= names
    assert '"numpydoc"' in conf and '"myst_parser"' in conf and '"sphinx.ext.autodoc"' in conf
