"""The HTML report renders in a real browser (headless Chromium), every figure loaded."""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from calib.atomic import atomic_write_text
from calib.reporting import build_report
from calib.results import FitResult, HeaderRecord

CHROMIUM = Path("/usr/bin/chromium")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.exists(), reason="needs headless Chromium at /usr/bin/chromium"
    ),
]

#: text that would mark the page if the lubricant name were executed instead of shown
INJECTED = "<script>document.body.setAttribute('data-pwned', 'yes')</script>"

#: added to a copy of the report only: reports, once loaded, whether every image decoded
CHECK_SCRIPT = """
<script>
window.addEventListener("load", function () {
  var images = Array.from(document.images);
  var broken = images.filter(function (img) { return !(img.complete && img.naturalWidth > 0); });
  var result = "CALIB-CHECK images=" + images.length + " broken=" + broken.length;
  document.title = result;
  var out = document.createElement("pre");
  out.id = "calib-check";
  out.textContent = result;
  document.body.appendChild(out);
});
</script>
"""


def _chromium(profile: Path, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    command = [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        *args,
    ]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture(scope="module")
def report(fitted_vc, tmp_path_factory):
    """The report of a real fit whose data file names the lubricant ``INJECTED``."""
    directory = tmp_path_factory.mktemp("browser") / "run"
    shutil.copytree(fitted_vc, directory)
    path = directory / "summary.json"
    result = FitResult.read(path)
    first = result.files[0]
    metadata = {**first.metadata, "lubricant": HeaderRecord(INJECTED, None, INJECTED, None)}
    result = result.replace(files=[dataclasses.replace(first, metadata=metadata)])
    atomic_write_text(path, result.to_json())
    return build_report(directory)


def test_every_figure_loads_and_text_stays_text(report, tmp_path):
    html = report.html.read_text(encoding="utf-8")
    # the copy may run the check script; the shipped report's policy forbids all scripts
    policy = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"
    assert policy in html
    checked = html.replace(policy, policy + "; script-src 'unsafe-inline'")
    checked = checked.replace("</body>", CHECK_SCRIPT + "</body>")
    copy = tmp_path / "check.html"
    copy.write_text(checked, encoding="utf-8")

    proc = _chromium(
        tmp_path / "profile", "--virtual-time-budget=10000", "--dump-dom", copy.as_uri()
    )
    dom = proc.stdout
    match = re.search(r"CALIB-CHECK images=(\d+) broken=(\d+)", dom)
    assert match, f"the check script did not run; stderr:\n{proc.stderr[-2000:]}"
    assert int(match.group(1)) == len(report.figures)
    assert int(match.group(2)) == 0
    assert "data-pwned=" not in dom  # the injected lubricant name was not executed
    assert "setAttribute('data-pwned', 'yes')" in dom  # ... but is shown as text


def test_screenshot_is_not_blank(report, tmp_path):
    from matplotlib.image import imread

    shot = tmp_path / "report.png"
    proc = _chromium(
        tmp_path / "profile",
        "--window-size=1280,2400",
        "--virtual-time-budget=10000",
        f"--screenshot={shot}",
        report.html.as_uri(),
    )
    assert shot.is_file(), f"no screenshot; stderr:\n{proc.stderr[-2000:]}"
    pixels = imread(shot)
    assert pixels.shape[:2] == (2400, 1280)
    rgb = np.round(pixels[..., :3] * 255).astype(np.uint32).reshape(-1, 3)
    colours = np.unique((rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2])
    assert len(colours) > 200  # text, tables and figures, not an empty white page
    assert (rgb.min(axis=1) < 128).mean() > 0.01  # a fair share of dark (ink) pixels
    keep = os.environ.get("CALIB_REPORT_SCREENSHOT")  # to look at it by eye
    if keep:
        shutil.copy(shot, keep)
