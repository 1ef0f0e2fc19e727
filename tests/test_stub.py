"""The hand-written type stub ``_core.pyi`` lists exactly what the compiled module exports."""

import pathlib
import re

import irslc._core as core

STUB = pathlib.Path(__file__).parents[1] / "python" / "irslc" / "_core.pyi"


def test_stub_matches_compiled_module():
    text = STUB.read_text()
    declared = set(re.findall(r"^(?:def|class) (\w+)", text, re.M))
    declared |= set(re.findall(r"^([A-Za-z]\w*): ", text, re.M))  # public module constants
    exported = {n for n in dir(core) if not n.startswith("_")}
    assert declared == exported
