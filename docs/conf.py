"""Sphinx configuration of the irslc documentation (``sphinx-build -W docs docs/_build/html``).

The API reference is generated from the docstrings of the *installed* package (``pip install -e
'.[docs]'`` or a wheel): the compiled ``irslc._core`` must be importable, so this file does not
put the source tree on ``sys.path``.
"""

from __future__ import annotations

import irslc

project = "irslc"
author = "The irslc developers"
copyright = "2026, The irslc developers"
release = irslc.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# myst: $…$ maths in docs/model.md, heading anchors so that "model.md#…" links resolve.
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

autodoc_default_options = {"members": True, "member-order": "bysource", "show-inheritance": False}
autodoc_typehints = "none"  # the numpydoc Parameters sections give the types
numpydoc_show_class_members = False  # autodoc's :members: lists them once
numpydoc_xref_param_type = False
# Every docstring is numpydoc (tests/test_docstrings.py checks them): no napoleon.

html_theme = "alabaster"
html_static_path: list[str] = []
html_title = f"irslc {release}"


def _readme_links(app, relative_path, parent_docname, content) -> None:
    """README.md and CHANGELOG.md are included from docs/: a link to a repository file outside
    docs/ (``tests/fuzz/README.md``, ``examples/study.toml``) has no page here, so it is shown as
    its text (the ``:relative-docs:`` option of the include fixes the links into docs/)."""
    import re

    if relative_path.name in ("README.md", "CHANGELOG.md") and parent_docname in (
        "readme",
        "changelog",
    ):
        content[0] = re.sub(r"\[([^\]]+)\]\((?!https?:|#|docs/)[^)\s]+\)", r"\1", content[0])


def setup(app) -> None:
    app.connect("include-read", _readme_links)
