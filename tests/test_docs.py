"""The documentation runs as written: every ```python block of a page is executed in order
in one namespace, every ```sh block of a tutorial page is run in a scratch copy of the
repository's diagrams, and each must succeed."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def blocks(page: Path, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", page.read_text(), re.DOTALL)


@pytest.mark.parametrize("page", sorted(DOCS.glob("*.md")), ids=lambda p: p.stem)
def test_python_examples_run(page):
    code = blocks(page, "python")
    assert code, f"{page.name} has no example"
    namespace: dict = {"__name__": f"docs_{page.stem}"}
    for snippet in code:
        exec(compile(snippet, str(page), "exec"), namespace)  # noqa: S102 (our own docs)


@pytest.mark.parametrize("page", sorted((DOCS / "tutorial").glob("*.md")),
                         ids=lambda p: p.stem)
def test_tutorial_commands_run(page, tmp_path):
    if "hrisim fmu export" in page.read_text() and shutil.which("gcc") is None:
        pytest.skip("exporting an FMU compiles C: needs gcc")
    shutil.copytree(ROOT / "diagrams", tmp_path / "diagrams")
    env = {k: v for k, v in os.environ.items() if k != "HRISIM_TRUST"}  # consent as written
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    commands = blocks(page, "sh")
    assert commands, f"{page.name} has no command"
    for script in commands:
        done = subprocess.run(["bash", "-e", "-c", script], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, f"{page.name}:\n{script}\n{done.stdout}\n{done.stderr}"
    namespace: dict = {"__name__": f"docs_{page.stem}"}
    cwd = Path.cwd()
    os.chdir(tmp_path)
    try:
        for snippet in blocks(page, "python"):
            exec(compile(snippet, str(page), "exec"), namespace)  # noqa: S102
    finally:
        os.chdir(cwd)
