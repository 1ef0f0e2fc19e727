"""Packaging (issue 13 item 1): the abi3 floor of the extension is requires-python's, the LICENSE
goes into the wheel, and `.ci/wheel` is valid bash. The wheel itself is built by `bash .ci/wheel`
(minutes of release build), not here."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _toml(name: str) -> dict:
    with open(ROOT / name, "rb") as fh:
        return tomllib.load(fh)


def test_abi3_floor_matches_requires_python():
    features = _toml("Cargo.toml")["dependencies"]["pyo3"]["features"]
    abi3 = [f for f in features if f.startswith("abi3-py")]
    assert len(abi3) == 1, features
    major, minor = abi3[0][len("abi3-py")], abi3[0][len("abi3-py") + 1 :]
    floor = re.fullmatch(
        r">=\s*(\d+)\.(\d+)", _toml("pyproject.toml")["project"]["requires-python"]
    )
    assert floor and (major, minor) == floor.groups()


def test_license_file_is_declared_and_present():
    project = _toml("pyproject.toml")["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    assert "MIT License" in (ROOT / "LICENSE").read_text()


@pytest.mark.skipif(shutil.which("bash") is None, reason="no bash")
def test_wheel_script_is_valid_bash_and_checks_what_it_promises():
    script = ROOT / ".ci" / "wheel"
    assert subprocess.run(["bash", "-n", str(script)]).returncode == 0
    text = script.read_text()
    for needle in ("--compatibility manylinux2014", "--zig", "licenses/LICENSE",
                   "cp310-abi3-manylinux", "command -v cargo", "irslc --version",
                   "irslc reproduce --only fig2"):  # fmt: skip
        assert needle in text, needle
