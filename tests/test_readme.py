"""The README's Python snippets run as written, one after the other (as a user pastes them into a session)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_readme_has_python_snippets():
    assert len(python_blocks()) >= 3


def test_readme_python_snippets_run(tmp_path, monkeypatch):
    """The thrust, steady-state, perfect-Laplacian, assessment and parameterization snippets: each name they use is
    defined in them (a snippet used V and faces it never made), and their folders are written where they say."""
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for number, block in enumerate(python_blocks()):
        try:
            exec(compile(block, f"README.md python block {number}", "exec"), namespace)
        except Exception as exc:  # name the block: the traceback alone points into exec
            pytest.fail(f"README python block {number} fails: {type(exc).__name__}: {exc}")
    assert (tmp_path / "out" / "cross" / "result.json").is_file()
    assert (tmp_path / "out" / "param").is_dir()
    assert namespace["res"].converged and namespace["res"].residual_max_rel <= 1e-9
