"""The page and the animation open in headless Chromium: every plot renders, the console
stays quiet and no image is broken. Skips where no Chromium is installed."""

import base64
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

from hrisim.cli import main

JOINT_PD = Path(__file__).resolve().parents[1] / "diagrams" / "joint_pd.yaml"
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium installed (Debian's "
                                "'chromium' package); the page is not opened in a browser")


def _open(page: Path) -> tuple[str, list[str]]:
    """The DOM after the page's scripts ran, and the console messages it logged."""
    done = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                           "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000",
                           "--dump-dom", page.as_uri()], capture_output=True, text=True,
                          timeout=120)
    return done.stdout, [line for line in done.stderr.splitlines() if ":CONSOLE" in line]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("browser")
    for name, kp in (("a", 18), ("b", 25)):
        result = CliRunner().invoke(main, ["run", str(JOINT_PD), "--out", str(root / name),
                                           "--no-plots", "--t-end", "0.5",
                                           "--set", f"pd.Kp={kp}"])
        assert result.exit_code == 0, result.output
    return root


def test_view_page_renders_every_plot_without_console_errors(runs):
    page = runs / "view.html"
    assert CliRunner().invoke(main, ["view", str(runs / "a"), str(runs / "b"), "-o",
                                     str(page)]).exit_code == 0
    dom, console = _open(page)
    assert console == []
    figures = re.split(r'<div id="(\w+)"[^>]*class="plotly-graph-div', dom)[1:]
    rendered = {name: 'class="main-svg"' in body
                for name, body in zip(figures[::2], figures[1::2])}
    assert rendered == {"arm": True, "signals": True, "differences": True}
    images = re.findall(r'<img src="data:image/svg\+xml;base64,([^"]+)"', dom)
    assert images and all(base64.b64decode(i).lstrip().startswith(b"<?xml") for i in images)


def test_animation_loads_as_an_image(runs):
    gif = runs / "arm.gif"
    assert CliRunner().invoke(main, ["animate", str(runs / "a"), "-o", str(gif)]).exit_code == 0
    page = runs / "gif.html"
    page.write_text("<body><img src='arm.gif' onload=\"document.body.dataset.width="
                    "this.naturalWidth\" onerror=\"document.body.dataset.width='broken'\">")
    dom, console = _open(page)
    assert console == []
    assert 'data-width="480"' in dom
