"""The browser view in a real headless browser (issue 19, item 4): ``autoop play --viewer browser`` serves the
scene and the status; Chromium (Debian's package, driven by Playwright) loads the page, sees the canvas and
"mode", changes the mood from the page's dropdown, and the session's recorded episodes show the new mood.

Skipped only where Chromium is not installed (``apt-get install -y chromium``; .ci/run installs it)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from autoop.data.store import Dataset

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="needs Chromium (apt-get install -y chromium)")


def _url(proc: subprocess.Popen, lines: list[str]) -> str:
    for line in proc.stdout:
        lines.append(line)
        m = re.search(r"browser view: (http://\S+)", line)
        if m:
            return m.group(1)
    raise AssertionError("autoop play ended without serving: " + "".join(lines))


def test_the_page_shows_the_scene_and_status_and_its_mood_control_changes_the_session(tmp_path):
    from playwright.sync_api import sync_playwright

    script = tmp_path / "walk.json"
    script.write_text(json.dumps({"events": [{"t": 0.0, "axis": "left_stick_y", "value": 0.3}]}))
    out = tmp_path / "played"
    cmd = [sys.executable, "-m", "autoop", "play", "--embodiment", "bdx", "--person-device", "scripted",
           "--script", str(script), "--policy", "scripted", "--viewer", "browser", "--port", "0",
           "--seconds", "60", "--out", str(out), "--json"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    try:
        url = _url(proc, lines)
        assert url.startswith("http://localhost:")
        reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
        reader.start()
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--use-gl=swiftshader",
                                                                        "--enable-unsafe-swiftshader"])
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 720})
                page.goto(url)
                page.wait_for_selector("canvas", timeout=60_000)  # the three.js scene
                page.wait_for_function("document.body.innerText.includes('mode')"
                                       " && document.body.innerText.includes('tracked')", timeout=60_000)
                text = page.inner_text("body")
                for key in ("tracked", "mode", "behavior", "dead-man", "takeover", "mood", "policy", "tick"):
                    assert key in text, (key, text)
                assert re.search(r"mood\s+default", text), text
                mood = page.locator("input.mantine-Select-input[value='default']").first
                mood.click()
                page.get_by_role("option", name="happy", exact=True).click()
                page.wait_for_function("/mood\\s+happy/.test(document.body.innerText)", timeout=30_000)
                page.get_by_role("button", name="quit").click()  # ends the session from the page
            finally:
                browser.close()
        assert proc.wait(timeout=60) == 0, "".join(lines)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    ds = Dataset.open(out)
    moods = [ds.episode(i).meta.mood for i in range(len(ds.episodes))]
    assert moods[0] == "default" and moods[-1] == "happy", moods
