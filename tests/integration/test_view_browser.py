"""The live view and the replay in a real headless browser (Debian's chromium, driven by Playwright).

A live fleet is watched and steered through the page; a recorded one is scrubbed and compared with
what `coop trace show` and the trace's own frames say. Every process is stopped by its own pid.
"""

from __future__ import annotations

import json
import os
import select
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from fleet import COOP, background_run, coop, descendants_of_run, registered_run, wait_for

from coop_actors.trace.load import frames
from coop_actors.trace.reader import TraceReader

# One worker runs the whole file: its tests share a module's fleet (and may read what an earlier one left).
pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("test_view_browser")]

SCENARIOS = Path(__file__).resolve().parents[2] / "coop_actors" / "scenarios"
BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
CHROMIUM = shutil.which("chromium")


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed, and CI must run the browser tests: .ci/run installs it")
        pytest.skip(
            "chromium is not installed on this machine (apt-get install chromium); CI installs it and runs these"
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            yield b
        finally:
            b.close()


@dataclass
class Viewer:
    """A `coop view` process, its page's address, and (once stopped) what it logged."""

    proc: subprocess.Popen[str]
    url: str
    log: str = ""
    stopped_in_s: float = 0.0


@contextmanager
def view(*args: str) -> Iterator[Viewer]:
    """`coop view ARGS` in the background; stopped by its pid at the end, its log then in `log`."""
    proc = subprocess.Popen([*COOP, "view", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    viewer = Viewer(proc, "")
    failed = True
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], 30)
        line = proc.stdout.readline() if ready else ""
        assert line.startswith("view http://127.0.0.1:"), line
        viewer.url = line.split()[1]
        yield viewer
        failed = False
    finally:
        if proc.poll() is None:
            started = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            viewer.stopped_in_s = time.monotonic() - started
        viewer.log = proc.stderr.read() if proc.stderr is not None else ""
        if failed:  # shown with the failure: what the view said, and whether it had exited
            sys.stderr.write(f"coop view exit code {proc.returncode}; its log:\n{viewer.log}\n")
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


def status_says(page: Any, text: str, timeout_ms: int = 40_000) -> str:
    page.wait_for_function(
        "t => document.querySelector('#status').textContent.includes(t)", arg=text, timeout=timeout_ms
    )
    return str(page.inner_text("#status"))


def test_the_live_page_shows_creatures_moving_steers_them_and_refuses_bad_input(browser: Any, tmp_path: Path) -> None:
    text = (SCENARIOS / "paper.toml").read_text()
    scenario = tmp_path / "idle.toml"  # the paper's co-op with no command: only the page will give one
    scenario.write_text(text[: text.index("[[commands]]")].replace("max_ticks = 3000", "max_ticks = 100000"))
    # On a wall clock the world does not wait for a late act: its motion is lost, its events are kept (once).
    with background_run(str(scenario), "--realtime", "40", "--no-trace", workdir=tmp_path / "run") as run:
        info = wait_for(lambda: registered_run(run.pid), 20, "the run to register")
        with view(info["run_id"], "--scenario", str(scenario)) as vp:
            url = vp.url
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url)
            page.wait_for_function("window.coopView.state.mode === 'live' && window.coopView.state.scene !== null")
            assert page.inner_text("#run") == f"run {info['run_id']}"

            page.click("#row-r3")
            page.select_option("#object-select", "Cylinder1")
            page.click("#btn-retrieve")
            assert status_says(page, "ok: retrieve r3 Cylinder1: applies at tick").startswith("ok")

            # Two frames, r3 somewhere else in the second: the page is live and r3 is on its way.
            tick, x, y = page.evaluate(
                "[window.coopView.state.scene.tick, +document.querySelector('#row-r3').dataset.x,"
                " +document.querySelector('#row-r3').dataset.y]"
            )
            page.wait_for_function(
                "([t, x, y]) => { const s = window.coopView.state.scene, r = s.bodies.find(b => b.name === 'r3');"
                " return s.tick > t && (r.x !== x || r.y !== y); }",
                arg=[tick, x, y],
                timeout=20_000,
            )

            # Bad input from the page: an unknown creature, and a point clicked outside the work area.
            page.evaluate("window.coopView.control('retrieve', {creature: 'r9', object: 'Cylinder1'})")
            assert "no creature named 'r9'" in status_says(page, "'r9'")
            page.select_option("#creature-select", "r1")
            page.click("#btn-move")
            box = page.locator("#area").bounding_box()
            page.mouse.click(box["x"] + 3, box["y"] + 3)  # the canvas's corner: beyond the work area's rim
            assert "outside the work area" in status_says(page, "outside the work area")

            # A kill and a restart go to the world, which carries them out as it does scheduled ones.
            page.select_option("#creature-select", "b2")
            page.click("#btn-kill")
            assert "ok: kill b2: applies at tick" in status_says(page, "kill b2")
            page.wait_for_function("window.coopView.state.scene.bodies.find(b => b.name === 'b2').alive === false")
            page.click("#btn-restart")
            assert "ok: restart b2: applies at tick" in status_says(page, "restart b2")
            page.wait_for_function("window.coopView.state.scene.bodies.find(b => b.name === 'b2').alive === true")

            # Faults changed live: every link's loss and latency, then a partition, which a heal ends.
            page.fill("#loss", "0.2")
            page.fill("#latency", "1..2")
            page.click("#btn-faults")
            assert "applies at tick" in status_says(page, "faults loss=0.2 latency=1..2")
            page.fill("#partition", "b1/r3")
            page.fill("#partition-ticks", "500")
            page.click("#btn-partition")
            assert "applies at tick" in status_says(page, "partition b1/r3 for 500 ticks")
            page.click("#btn-heal")
            assert "applies at tick" in status_says(page, "heal every partition")
            page.fill("#partition", "b1/r9")
            page.click("#btn-partition")
            assert "no creature named 'r9'" in status_says(page, "'r9'")

            # r3 brings Cylinder1 home and the run ends; the page says so and sends nothing to it any more.
            page.wait_for_function("window.coopView.state.ended === 'done'", timeout=60_000)
            page.evaluate("window.coopView.control('sleep', {creature: 'r1'})")
            assert "has ended" in status_says(page, "has ended")
            with urllib.request.urlopen(url + "api/state", timeout=10) as resp:
                stats = json.loads(resp.read())
            page.close()
        out, _ = run.communicate(timeout=60)
    doc = json.loads(out.strip().splitlines()[-1])
    started = [e for e in doc["events"] if e["kind"] == "task_started"]
    assert [(e["creature"], e.get("object")) for e in started] == [("r3", "Cylinder1")]
    assert [t["status"] for t in doc["tasks"]] == ["done"]
    # Nothing refused by the view reached the world: it rejected no command and saw none of them.
    assert doc["world"]["rejected"] == 0
    assert not [e for e in doc["events"] if e["kind"] in ("command_ignored", "intervention", "slept")]
    assert [(e["kind"], e["creature"]) for e in doc["events"] if e["kind"] in ("died", "killed", "restarted")] == [
        ("killed", "b2"),
        ("restarted", "b2"),
    ]
    assert doc["counters"]["b2"]["inc"] == 2
    changes = [e for e in doc["events"] if e["kind"] == "faults_changed"]
    assert [e["reason"].split()[0] for e in changes] == ["loss=0.2", "partition", "heal"]
    (phase,) = doc["faults"]["phases"]
    assert (phase["start"], phase["loss"], phase["latency"]) == (changes[0]["tick"], 0.2, [1, 2])
    (part,) = doc["faults"]["partitions"]
    assert (part["start"], part["end"], part["groups"]) == (changes[1]["tick"], changes[2]["tick"], [["b1"], ["r3"]])
    assert doc["checks"]["rf_delivery"]["count"] == 0, doc["checks"]["rf_delivery"]  # the ledger agrees
    assert stats["controls"]["sent"] == 6
    assert stats["controls"]["rejected_by"] == {
        "unknown_creature": 2,
        "outside_area": 1,
        "run_ended": 1,
    }
    assert "view_control_rejected" in vp.log and "reason=unknown_creature" in vp.log
    assert vp.proc.returncode == 0


def test_the_page_draws_the_work_area_and_its_legend_before_any_scene_arrives(browser: Any, tmp_path: Path) -> None:
    from io import BytesIO

    from PIL import Image

    from coop_actors.view.legend import LEGEND

    # Every scene the view pushes is held back on the way to the page: what it draws comes from the hello alone.
    with background_run("paper", "--realtime", "5", "--no-trace", workdir=tmp_path / "run") as run:
        info = wait_for(lambda: registered_run(run.pid), 20, "the run to register")
        with view(info["run_id"]) as vp:  # no --scenario: the view asks the run's world for it
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            held: list[str] = []

            def route(ws: Any) -> None:
                server = ws.connect_to_server()
                ws.on_message(server.send)
                server.on_message(lambda m: held.append(m) if '"type":"scene"' in m else ws.send(m))

            page.route_web_socket("**/ws", route)
            page.goto(vp.url)
            page.wait_for_function("window.coopView.state.mode === 'live' && window.coopView.state.view !== null")
            page.wait_for_function("() => document.querySelectorAll('#legend li').length > 0")
            wait_for(lambda: held, 20, "the view to push a scene the page never gets")
            drawn = page.evaluate(
                "(() => { const s = window.coopView.state, v = s.view;"
                " return {scenes: s.scenes, tick: s.layout.tick,"
                " bodies: s.layout.bodies.map(b => [b.name, v.px(b.x), v.py(b.y)]),"
                " rim: [v.px(s.layout.radius), v.py(0)], ratio: window.devicePixelRatio}; })()"
            )
            png = page.locator("#area").screenshot()
            shot = Image.open(BytesIO(png)).convert("L")
            (tmp_path / "before-the-first-tick.png").write_bytes(png)
            legend = page.eval_on_selector_all("#legend li", "items => items.map(i => i.textContent)")
            page.close()
    assert drawn["scenes"] == 0 and drawn["tick"] is None  # the picture is the scenario's, before its first tick
    assert sorted(name for name, _x, _y in drawn["bodies"]) == ["b1", "b2", "r1", "r2", "r3"]
    k = 1 / drawn["ratio"]  # canvas pixels to screenshot pixels
    for name, x, y in drawn["bodies"]:  # a dark disc there (a beacon's has a white cross at its centre)
        cx, cy = round(x * k), round(y * k)
        near = [shot.getpixel((cx + dx, cy + dy)) for dx in (-2, 2) for dy in (-2, 2)]
        assert max(near) < 80, f"{name} is not drawn where the scenario puts it: {near}"
    rim_x, rim_y = round(drawn["rim"][0] * k), round(drawn["rim"][1] * k)
    assert min(shot.getpixel((x, rim_y)) for x in range(rim_x - 2, rim_x + 3)) < 128, "the work area's rim is missing"
    assert legend == [m.label for m in LEGEND]


def test_a_replay_scrubbed_to_tick_100_shows_the_positions_and_plans_the_trace_holds(
    browser: Any, tmp_path: Path
) -> None:
    # A planted bug that the locate checker flags, so that the replay has violations to jump to.
    trace = tmp_path / "paper.mcap"
    env = {**os.environ, "COOP_MUTANT": "locate_answers_the_origin", "PYTHONPATH": f"{BENCH / 'mutant_site'}:{BENCH}"}
    _code, doc, err = coop("run", "paper", "--seed", "1", "--trace", str(trace), env=env)
    assert doc["ticks"] > 110 and doc["checks"]["audit"]["locate"]["count"] > 0, err[-2000:]
    shown = coop("trace", "show", str(trace), "--ticks", "100..100")[1]
    plans = {r["sender"]: r["text"].split(" plan: ", 1)[1] for r in shown["rows"] if r["kind"] == "plan"}
    with TraceReader(str(trace)) as reader:
        at100 = {b.name: f"({b.x}, {b.y})" for _t, f in frames(reader, (100, 100)) for b in f.bodies}
    with view(str(trace)) as vp:
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(vp.url)
        page.wait_for_function("window.coopView.state.mode === 'replay' && window.coopView.state.scene !== null")
        page.fill("#tick-input", "100")
        page.press("#tick-input", "Enter")
        page.wait_for_function("window.coopView.state.scene.tick === 100")
        rows = page.eval_on_selector_all(
            "#creatures tbody tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))"
        )
        assert {r[0]: r[3] for r in rows} == at100 and len(at100) == 5
        assert {r[0]: r[2] for r in rows} == plans

        page.click("#btn-fwd")
        page.wait_for_function("window.coopView.state.scene.tick === 101")
        first = page.locator("#timeline li[data-kind='help_requested']").first
        first.click()
        page.wait_for_function(f"window.coopView.state.scene.tick === {first.get_attribute('data-tick')}")
        violation = page.locator("#violations li.jump").first
        assert "locate" in violation.inner_text()
        violation.click()
        page.wait_for_function(f"window.coopView.state.scene.tick === {violation.get_attribute('data-tick')}")
        start = page.evaluate("window.coopView.state.scene.tick")
        page.click("#btn-play")
        page.wait_for_function(f"window.coopView.state.scene.tick >= {start + 20}", timeout=20_000)
        page.click("#btn-play")
        assert page.inner_text("#btn-play") == "play"
        scene_count = page.evaluate("window.coopView.state.scenes")
    # Stopped with its page still open: it tells the page, and does not wait for the page to go.
    page.wait_for_function("document.querySelector('#mode').textContent === 'disconnected'")
    page.close()
    assert scene_count > 5
    assert vp.proc.returncode == 0 and vp.stopped_in_s < 5


def test_coop_run_view_serves_the_page_while_the_run_lasts_and_leaves_no_process(tmp_path: Path) -> None:
    proc = subprocess.run(
        [*COOP, "run", "paper", "--view", "--no-trace", "--json", "--workdir", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "view http://127.0.0.1:" in proc.stderr
    run_id = json.loads(proc.stdout.strip().splitlines()[-1])["run_id"]
    assert descendants_of_run(run_id) == []  # the view was started with the run id: it is gone too


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["no-such-trace.mcap"], "does not exist"),
        (["--port", "70000"], "--port"),
        (["Not A Run"], "neither a trace file nor a run id"),
        (["--connect", "tcp/127.0.0.1:1"], "--connect needs a RUN_ID"),
    ],
)
def test_bad_view_arguments_exit_2_naming_what_is_wrong(args: list[str], says: str) -> None:
    proc = subprocess.run([*COOP, "view", *args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and says in proc.stderr, proc.stderr
