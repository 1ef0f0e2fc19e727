"""The hand-written type stub ``_core.pyi`` lists exactly what the compiled module exports."""

import pathlib
import re

import irslc._core as core

STUB = pathlib.Path(__file__).parents[1] / "python" / "irslc" / "_core.pyi"


def test_stub_matches_compiled_module():
    text = STUB.read_text()
    # stub-only helpers (``class _Result``) are private, like the module's own private names
    declared = {n for n in re.findall(r"^(?:def|class) (\w+)", text, re.M) if n[0] != "_"}
    declared |= set(re.findall(r"^([A-Za-z]\w*): ", text, re.M))  # public module constants
    exported = {n for n in dir(core) if not n.startswith("_")}
    assert declared == exported
