"""The dashboard in headless Chromium: it renders (the screenshot is not blank), logs nothing
to the console, its table filters and sorts, and its section on three dimensions (the 3-D
families and the rotation probe) is there with its figures decoded.

Needs Debian's ``chromium`` package (``make test`` installs it when run as root with apt-get)
or ``IMPACTBENCH_CHROMIUM`` naming a Chromium or Chrome binary; skipped, saying so, without one.
"""

from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from impactbench.store import Store

from .dashboard_data import replay_rows
from .storefill import add_3d, fill, rod_family


def _chromium() -> str | None:
    named = os.environ.get("IMPACTBENCH_CHROMIUM")
    if named:
        return named
    return next((path for name in ("chromium", "chromium-browser") if (path := shutil.which(name))), None)


CHROMIUM = _chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="no Chromium browser found: install Debian's `chromium` package (`make test` does so when run as root "
    "with apt-get) or set IMPACTBENCH_CHROMIUM to a Chromium binary",
)


def _chromium_run(url: str, profile: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """One headless Chromium on ``url`` with a fresh profile; nothing goes to the network."""
    assert CHROMIUM is not None
    command = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        *args,
        url,
    ]
    return subprocess.run(command, capture_output=True, text=True, timeout=180, check=False)


def _console(stderr: str) -> list[str]:
    """The page's console messages (Chromium logs each as ``INFO:CONSOLE``, whatever its level)."""
    return [line for line in stderr.splitlines() if ":CONSOLE" in line]


def test_console_check_catches_a_script_error(tmp_path: Path) -> None:
    """The check below can fail: an uncaught error in a page shows as a console line."""
    page = tmp_path / "bad.html"
    page.write_text("<html><body><p>x</p><script>no_such_function();</script></body></html>")
    result = _chromium_run(page.as_uri(), tmp_path / "profile", "--dump-dom")
    assert any("no_such_function" in line for line in _console(result.stderr))


@pytest.fixture(scope="module")
def dashboard(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The dashboard of one run of real pymunk and MuJoCo replays of a small rod family, with
    MuJoCo's replays of two 3-D families and their rotation probes."""
    from impactbench.report import write_report

    out = tmp_path_factory.mktemp("browser")
    with Store.open(out / "results.sqlite") as store:
        fill(store, rod_family(3, 2), engines=("pymunk", "mujoco"), presets=("default", "accurate"))
        add_3d(store)
    return write_report(out / "results.sqlite", out)


def test_dashboard_renders_and_logs_nothing(dashboard: Path, tmp_path: Path) -> None:
    from PIL import Image

    shot = tmp_path / "shot.png"
    result = _chromium_run(
        dashboard.as_uri(), tmp_path / "profile", "--hide-scrollbars", "--window-size=1280,4000", f"--screenshot={shot}"
    )
    assert shot.exists(), result.stderr[-2000:]
    assert _console(result.stderr) == []
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=np.int16)
    ink = (np.abs(pixels - 255).sum(axis=2) > 60).mean()
    colours = len(np.unique(pixels.reshape(-1, 3)[::7], axis=0))
    # A blank or unstyled page has almost no ink and few colours; figures bring both.
    assert ink > 0.03, f"only {100 * ink:.2f} % of the screenshot is not white"
    assert colours > 200, f"only {colours} colours in the screenshot"


def _shown_rows(dom: str) -> list[list[str]]:
    """The data-v keys of each row the table shows in a dumped DOM."""
    body = dom[dom.index('id="replays"') :].split("<tbody>")[1].split("</tbody>")[0]
    return [re.findall(r'<td data-v="([^"]*)"', cells) for cells in re.findall(r"<tr>(.*?)</tr>", body)]


def test_table_filters_and_sorts_in_the_browser(dashboard: Path, tmp_path: Path) -> None:
    """``#filter=mujoco&sort=7``: only MuJoCo rows are shown, ordered by the error column."""
    total = len(replay_rows(dashboard.read_text()))
    result = _chromium_run(dashboard.as_uri() + "#filter=mujoco&sort=7", tmp_path / "profile", "--dump-dom")
    assert _console(result.stderr) == []
    shown = _shown_rows(result.stdout)
    assert 0 < len(shown) < total
    assert all(keys[4] == "mujoco" for keys in shown)
    errors = [float(keys[7] or "inf") for keys in shown]
    assert errors == sorted(errors)
    assert f'<span id="shown">{len(shown)} rows</span>' in result.stdout


_PAGED = """
<script>
document.body.setAttribute('data-static', JSON.stringify(Array.prototype.map.call(
  document.getElementById('replays').tBodies[0].rows, function (r) { return r.innerText; })));
window.addEventListener('load', function () {
  var body = document.getElementById('replays').tBodies[0];
  var first = Array.prototype.map.call(body.rows, function (r) { return r.innerText; });
  document.getElementById('more').click();
  document.body.setAttribute('data-paged', JSON.stringify(
    [first, body.rows.length, document.getElementById('shown').textContent, document.getElementById('more').hidden]));
});
</script>
"""


def test_the_table_shows_a_page_at_a_time_as_the_server_wrote_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, dashboard: Path
) -> None:
    """With pages of 4 rows: 4 shown, "show more" adds 4; the rows the script renders read as
    the rows written in Python (numbers formatted as ``%.3g``, failures in bold)."""
    import json

    import impactbench.report as report

    monkeypatch.setattr(report, "TABLE_PAGE", 4)
    page = report.write_report(dashboard.parent / "results.sqlite", tmp_path)
    total = len(replay_rows(page.read_text()))
    assert total > 8
    script = _PAGED.replace("<script>", "<script>/* runs before the table's own script */")
    page.write_text(page.read_text().replace("</table><button id='more'", "</table>" + script + "<button id='more'"))
    result = _chromium_run(page.as_uri(), tmp_path / "profile", "--dump-dom")
    assert _console(result.stderr) == []
    static = json.loads(html.unescape(re.search(r'data-static="([^"]*)"', result.stdout).group(1)))
    first, rows, shown, hidden = json.loads(html.unescape(re.search(r'data-paged="([^"]*)"', result.stdout).group(1)))
    assert first == static and len(first) == 4
    assert rows == 8 and shown == f"{total} rows, the first 8 shown" and hidden is (total <= 8)


_DECODED = """
<script>
window.addEventListener('load', function () {
  var section = document.getElementById('spatial');
  var images = section.querySelectorAll('img');
  var decoded = Array.prototype.filter.call(images, function (i) { return i.complete && i.naturalWidth > 100; });
  var probe = section.querySelector('table.probe');
  document.body.setAttribute('data-spatial', images.length + ' ' + decoded.length + ' ' +
    (probe ? probe.tBodies[0].rows.length : -1));
});
</script>
"""


def test_the_3d_section_and_its_figures_render_in_the_browser(dashboard: Path, tmp_path: Path) -> None:
    """Every figure of the section decodes (an SVG that fails to parse has no natural width), the
    probe table has one row per stored probe, and a filter on a 3-D family keeps only its rows."""
    with Store.open(dashboard.parent / "results.sqlite", readonly=True) as store:
        probes = len(store.probes())
    page = tmp_path / "index.html"
    page.write_text(dashboard.read_text().replace("</body>", _DECODED + "</body>"))
    result = _chromium_run(page.as_uri() + "#filter=capsule-3d", tmp_path / "profile", "--dump-dom")
    assert _console(result.stderr) == []
    counts = re.search(r'data-spatial="(\d+) (\d+) (-?\d+)"', result.stdout)
    assert counts, result.stdout[:500]
    images, decoded, rows = map(int, counts.groups())
    assert images >= 3 and decoded == images and rows == probes
    shown = _shown_rows(result.stdout)
    assert 0 < len(shown) < len(replay_rows(dashboard.read_text()))
    assert all(keys[1] == "capsule-3d" for keys in shown)
