"""The README's pictures of the live view and of a replay, taken in headless chromium with Playwright.

    python benchmarks/view_screenshots.py [--out docs]

Live: the paper's run at 60 ticks a second (so that a person could follow it), its page caught while
r2 helps r3 past Triangle4. Before the first scene: a second page of the same run, every scene held
back on its way, so it shows what the hello alone draws (the scenario at its start). Replay: the same
run's trace, scrubbed to tick 100. Each PNG is reduced to a small palette so that it stays small in the repository.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from bench_view import COOP, start_view, stop

WIDTH, HEIGHT = 1280, 760


def _save(page: Any, path: Path) -> None:
    from PIL import Image

    raw = path.with_suffix(".raw.png")
    page.screenshot(path=str(raw))
    with Image.open(raw) as im:
        im.convert("RGB").quantize(colors=128).save(path, optimize=True)
    raw.unlink()
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)")


def _without_scenes(ws: Any) -> None:
    """Pass the page's WebSocket through, except the scenes the view pushes."""
    server = ws.connect_to_server()
    ws.on_message(server.send)
    server.on_message(lambda m: None if '"type":"scene"' in m else ws.send(m))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs", help="folder for view-live.png, view-first.png and view-replay.png")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="view-shots-") as tmp, sync_playwright() as pw:
        env = {**os.environ, "XDG_RUNTIME_DIR": tmp}  # the view follows this script's run, no other
        trace = Path(tmp) / "paper.mcap"
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        view, url = start_view(["--scenario", "paper"], env)
        run = subprocess.Popen(
            [*COOP, "run", "paper", "--realtime", "60", "--trace", str(trace)], env=env, stdout=subprocess.DEVNULL
        )
        try:
            page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
            page.goto(url)
            page.wait_for_function("window.coopView.state.mode === 'live'", timeout=30_000)
            page.click("#row-r3")
            page.wait_for_function(
                "(() => { const s = window.coopView.state.scene; return s && s.tick >= 62 && s.help.length; })()",
                timeout=60_000,
            )
            _save(page, out / "view-live.png")
            first = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
            first.route_web_socket("**/ws", _without_scenes)
            first.goto(url)
            first.wait_for_function(
                "window.coopView.state.mode === 'live' && window.coopView.state.view !== null", timeout=30_000
            )
            _save(first, out / "view-first.png")
            first.close()
            run.wait(120)
        finally:
            stop(run)
            stop(view)
        view, url = start_view([str(trace)], env)
        try:
            page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
            page.goto(url)
            page.wait_for_function("window.coopView.state.scene !== null", timeout=30_000)
            page.fill("#tick-input", "100")
            page.press("#tick-input", "Enter")
            page.wait_for_function("window.coopView.state.scene.tick === 100")
            page.click("#row-r2")
            _save(page, out / "view-replay.png")
        finally:
            stop(view)
        browser.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
