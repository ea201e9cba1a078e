"""`totalcapture report`: the page opened in a real browser (Debian's chromium, driven by
Playwright): no console error, the viewer's canvas shows the mesh, the slider changes the frame,
nothing is fetched from the network."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from run_fixtures import needs_p2s, pose2sim_run, synthetic_run  # noqa: F401 (fixtures)
from totalcapture.cli import main as cli_main
from totalcapture.report import write_report

CHROMIUM = shutil.which("chromium")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (scripts/setup.sh installs it)")
BROWSER_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]


def _open(page_path: Path, actions):
    """Open the page with the network cut off; run actions(page); return (console messages, requests
    that left the machine, actions' result)."""
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            messages, outside = [], []
            page.on("console", lambda m: messages.append((m.type, m.text)))
            page.on("pageerror", lambda e: messages.append(("pageerror", str(e))))

            def block(route):
                outside.append(route.request.url)
                route.abort()
            page.route("http*://**", block)
            page.goto(page_path.resolve().as_uri())
            page.wait_for_function("document.body.dataset.viewerReady === '1'", timeout=180_000)
            return messages, outside, actions(page)
        finally:
            browser.close()


def _canvas_pixels(page) -> np.ndarray:
    import io
    from PIL import Image
    png = page.locator("#tc-canvas").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _look_and_slide(page):
    before = _canvas_pixels(page)
    frame0 = page.evaluate("document.body.dataset.viewerFrame")
    slider = page.locator("#tc-slider")
    last = int(slider.get_attribute("max"))
    slider.fill(str(last))                                       # fires "input", as a drag does
    page.wait_for_function(f"document.body.dataset.viewerFrame !== '{frame0}'")
    after, frame1 = _canvas_pixels(page), page.evaluate("document.body.dataset.viewerFrame")
    slider.fill("0")                                             # and back: the first frame again
    page.wait_for_function(f"document.body.dataset.viewerFrame === '{frame0}'")
    again = _canvas_pixels(page)
    return before, after, again, frame0, frame1


def _check(messages, outside, result, last_frame: int):
    before, after, again, frame0, frame1 = result
    assert not [m for m in messages if m[0] in ("error", "pageerror")], messages
    assert outside == []
    background = before[5, 5]
    h, w = before.shape[:2]
    centre = before[h // 2 - 3:h // 2 + 3, w // 2 - 3:w // 2 + 3]     # the viewer aims at the first person's pelvis
    assert np.abs(centre - background).sum(axis=2).min() > 30      # the mesh, not the background, is in the middle
    assert (frame0, frame1) == ("0", str(last_frame))
    assert np.abs(after - before).sum(axis=2).astype(bool).mean() > 0.002   # the person moved on screen
    assert np.abs(again - before).max() <= 2                       # the same picture as at the start


@needs_chromium
def test_report_of_a_synthetic_run_in_chromium(frank, synthetic_run, tmp_path):
    out = write_report(synthetic_run, tmp_path / "report.html")
    text = out.read_text()
    assert "<script src" not in text and "<link" not in text       # everything inline
    assert text.count("<svg") >= 6                                 # 3 plots for each of two people
    assert "synthetic failure" in text                              # the failed frames are listed
    _check(*_open(out, _look_and_slide), last_frame=39)


@needs_chromium
@needs_p2s
def test_report_of_a_real_run_in_chromium(frank, pose2sim_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(pose2sim_run, run)
    assert cli_main(["report", str(run), "--quiet"]) == 0
    text = (run / "report.html").read_text()
    assert text.count("data:image/jpeg;base64,") == 4               # one overlay frame, four cameras
    _check(*_open(run / "report.html", _look_and_slide), last_frame=11)


def test_report_refuses_an_unfinished_run(synthetic_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(synthetic_run, run)
    (run / "summary.json").unlink()
    assert cli_main(["report", str(run), "--quiet"]) == 1
    assert "unfinished run" in capsys.readouterr().err
    assert not (run / "report.html").exists()
