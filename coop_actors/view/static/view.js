// The page: one WebSocket to the view, the scene it pushes (live) or sends on request (replay),
// and the operator's controls. Every control goes to the server as JSON and is checked there;
// the page only says what came back.
"use strict";

const $ = (id) => document.getElementById(id);
const state = {
  mode: "connecting", run: null, scene: null, layout: null, selected: null, armed: null, dragging: null,
  unsupported: {}, replay: null, playing: false, nextId: 1, scenes: 0, view: null, ended: null,
};
let ws = null;
let playTimer = null;

// ------------------------------------------------------------------ the connection

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onmessage = (ev) => receive(JSON.parse(ev.data));
  ws.onclose = () => {
    setStatus("the view has stopped (or the connection broke); reload to reconnect", false);
    $("mode").textContent = "disconnected";
  };
}

function send(msg) {
  if (!ws || ws.readyState !== WebSocket.OPEN) {
    setStatus("not connected to the view", false);
    return null;
  }
  const id = state.nextId++;
  ws.send(JSON.stringify({ ...msg, id }));
  return id;
}

function control(op, fields) {
  return send({ type: "control", control: { op, ...fields } });
}

function receive(msg) {
  if (msg.type === "hello") hello(msg);
  else if (msg.type === "scene") showScene(msg);
  else if (msg.type === "events") queueEvents(msg.events);
  else if (msg.type === "reply") reply(msg);
}

function hello(msg) {
  Object.assign(state, { mode: msg.mode, run: msg.run || null, unsupported: msg.unsupported || {}, scene: null });
  state.layout = msg.layout || null; // the scenario where it starts: drawn until the first scene arrives
  if (msg.legend) fillLegend(msg.legend);
  if (state.layout) fillSelects(state.layout);
  state.fps = msg.fps || 5;
  state.replay = msg.replay || null;
  $("mode").textContent = msg.mode;
  $("run").textContent = msg.run ? `run ${msg.run}` : "";
  $("timeline").replaceChildren();
  eventQueue = [];
  $("replay-bar").hidden = !state.replay;
  $("violations-box").hidden = !state.replay;
  for (const b of document.querySelectorAll("#operator button[data-op]")) {
    const why = state.unsupported[b.dataset.op];
    b.disabled = Boolean(why);
    b.title = why || "";
  }
  if (msg.mode === "waiting") setStatus(msg.waiting_for, true);
  else if (msg.mode === "live") {
    setStatus(`watching run ${msg.run} live`, true);
    if (state.selected) send({ type: "follow", creature: state.selected });
  }
  else if (msg.mode === "replay") {
    const r = msg.replay;
    setStatus(`replay of run ${msg.run}: ticks ${r.first}..${r.last}, outcome ${r.outcome || "unknown"}`, true);
  }
  if (state.replay) startReplay(state.replay);
  draw();
}

function fillLegend(marks) {
  const items = marks.map((m) => {
    const li = document.createElement("li");
    const c = document.createElement("canvas");
    c.width = 30; c.height = 12;
    drawSwatch(c, m);
    const t = document.createElement("span");
    t.textContent = m.label;
    li.append(c, t);
    return li;
  });
  $("legend").replaceChildren(...items);
}

function setStatus(text, ok) {
  const s = $("status");
  s.textContent = text;
  s.className = ok ? "ok" : "error";
}

function reply(msg) {
  setStatus((msg.ok ? "ok: " : "error: ") + msg.message, msg.ok);
  const li = document.createElement("li");
  li.textContent = (msg.ok ? "ok: " : "error: ") + msg.message;
  li.className = msg.ok ? "ok" : "error";
  $("replies").prepend(li);
  while ($("replies").children.length > 6) $("replies").lastChild.remove();
}

// ------------------------------------------------------------------ what a scene shows

function showScene(scene) {
  state.scene = scene;
  state.scenes += 1;
  state.ended = scene.ended;
  setText($("tick"), String(scene.tick)); // the canvas's own tick: the panels below may be a moment behind
  if (state.replay) {
    fillPanels();
    replayShown(scene.tick);
  } else {
    schedulePanels();
  }
  draw();
}

// Live, the text panels follow at most PANEL_HZ times a second: a person reads them no faster. They are
// filled in the frame that draws the canvas, not in a frame of their own: each frame costs a software
// browser a composite of the whole page, which is most of what a scene costs it.
const PANEL_HZ = 3;
let panelTimer = null;
let panelsStale = false;
let panelsAt = -Infinity;

function panelsIfDue(now) {
  if (!panelsStale || now - panelsAt < 1000 / PANEL_HZ - 20) return; // 20 ms: a frame's jitter
  fillPanels();
}

// What the next frame that draws a scene does not fill (the run paused or ended), a frame of its own does,
// a little after the panels fell due: later than the next scene would come at the default 5 a second.
function schedulePanels() {
  panelsStale = true;
  clearTimeout(panelTimer);
  const due = Math.max(0, panelsAt + 1000 / PANEL_HZ - performance.now());
  panelTimer = setTimeout(() => requestAnimationFrame(() => { if (panelsStale) fillPanels(); }), due + 250);
}

function fillPanels() {
  clearTimeout(panelTimer);
  panelsStale = false;
  panelsAt = performance.now();
  flushEvents();
  const scene = state.scene;
  if (!scene) return;
  setText($("tps"), scene.tps ? `${scene.tps} ticks/s` : "");
  setText($("ended"), scene.ended && state.mode === "live" ? `ended: ${scene.ended}` : "");
  if (state.mode === "live" && scene.violations && scene.violations.length) {
    $("violations-box").hidden = false;
    fillViolations(scene.violations);
  }
  fillSelects(scene);
  fillCreatures(scene);
  fillFaults(scene);
}

// Drawing waits for the browser's next frame: scenes that arrive before it are drawn once, as the last of them.
let drawPending = false;
function draw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame((now) => { drawPending = false; drawNow(); if (!state.replay) panelsIfDue(now); });
}

function drawNow() {
  const c = $("area");
  const px = Math.round(c.clientWidth * (window.devicePixelRatio || 1));
  if (c.width !== px) { c.width = px; c.height = px; }
  state.view = drawScene(c, state.scene || state.layout, state);
}

function fillSelects(scene) {
  for (const [id, names] of [["creature-select", scene.bodies.map((b) => b.name)], ["object-select", scene.objects.map((o) => o.name)]]) {
    const sel = $(id);
    const have = [...sel.options].map((o) => o.value).join(",");
    if (have === names.join(",")) continue;
    const keep = sel.value;
    sel.replaceChildren(...names.map((n) => new Option(n, n)));
    if (names.includes(keep)) sel.value = keep;
  }
  if (state.selected) $("creature-select").value = state.selected;
}

// Rows and cells are made once and then only given new text: a scene arrives up to fps times a second,
// and rebuilding the table each time would cost the browser more than drawing the canvas.
function setText(el, text) {
  if (el.textContent !== text) el.textContent = text;
}

function fillCreatures(scene) {
  const body = $("creatures").tBodies[0];
  const names = scene.bodies.map((b) => b.name).join(",");
  if (body.dataset.names !== names) {
    body.dataset.names = names;
    body.replaceChildren(...scene.bodies.map((b) => {
      const tr = document.createElement("tr");
      tr.id = `row-${b.name}`;
      for (let i = 0; i < 7; i++) tr.append(document.createElement("td"));
      tr.onclick = () => select(b.name);
      return tr;
    }));
  }
  for (const b of scene.bodies) {
    const tr = $(`row-${b.name}`);
    tr.dataset.x = b.x;
    tr.dataset.y = b.y;
    const cls = (b.name === state.selected ? "selected " : "") + (b.alive ? "" : "gone");
    if (tr.className !== cls) tr.className = cls;
    const c = b.counters || {};
    const cells = [b.name, b.kind || "?", (b.plan || "-") + (b.asleep ? " (asleep)" : ""), `(${b.x}, ${b.y})`,
      c.rf_sent ?? "", c.rf_delivered ?? "", c.rf_dropped ?? ""];
    cells.forEach((t, i) => setText(tr.cells[i], String(t)));
  }
}

function fillFaults(scene) {
  setText($("tally"), Object.entries(scene.tally).map(([k, n]) => `${k} ${n}`).join(", "));
  const key = scene.faults.map((f) => f.text).join("\n");
  if ($("faults").dataset.key === key) return;
  $("faults").dataset.key = key;
  const rows = scene.faults.slice().reverse().map((f) => Object.assign(document.createElement("li"), { textContent: f.text }));
  $("faults").replaceChildren(...rows);
}

function eventText(e) {
  const extra = Object.entries(e).filter(([k, v]) => !["tick", "kind", "creature"].includes(k) && v !== null)
    .map(([k, v]) => `${k}=${v}`).join(" ");
  return `t=${e.tick} ${e.creature} ${e.kind} ${extra}`.trim();
}

// Live, events wait for the next panel update and go in at once: one change to the list, not one per event.
let eventQueue = [];
function queueEvents(events) {
  for (const e of events) eventQueue.push(e);
  if (state.replay) flushEvents();
  else schedulePanels();
}

function flushEvents() {
  if (!eventQueue.length) return;
  const events = eventQueue;
  eventQueue = [];
  addEvents(events, true);
}

function addEvents(events, newestFirst) {
  const box = $("timeline");
  const rows = [];
  for (const e of events) {
    if (e.kind === "encounter") continue; // every bump between two bodies: too many to read
    const li = document.createElement("li");
    li.textContent = eventText(e);
    li.dataset.tick = e.tick;
    li.dataset.kind = e.kind;
    if (state.replay) { li.className = "jump"; li.onclick = () => seek(e.tick); }
    rows.push(li);
  }
  const keep = 1000; // rows shown; older ones go
  if (rows.length > keep) rows.splice(0, rows.length - keep); // the newest are kept, as below
  if (newestFirst) box.prepend(...rows.reverse()); else box.append(...rows);
  while (box.children.length > keep) (newestFirst ? box.lastChild : box.firstChild).remove();
}

function fillViolations(list) {
  $("violations").replaceChildren(...list.map((v) => {
    const li = Object.assign(document.createElement("li"), { textContent: `t=${v.tick} ${v.checker}: ${v.detail}` });
    li.dataset.tick = v.tick;
    if (state.replay) { li.className = "jump"; li.onclick = () => seek(v.tick); }
    return li;
  }));
  if (!list.length) $("violations").replaceChildren(Object.assign(document.createElement("li"), { textContent: "none: every checker passed" }));
}

// ------------------------------------------------------------------ the operator's controls

function select(name) {
  state.selected = name;
  // Live, the view observes the selected creature only: every creature observed costs the run's router.
  if (state.mode === "live") send({ type: "follow", creature: name });
  $("creature-select").value = name;
  if (state.scene) fillCreatures(state.scene);
  draw();
}

function arm(mode, text) {
  state.armed = state.armed === mode ? null : mode;
  for (const b of document.querySelectorAll("button.armed")) b.classList.remove("armed");
  if (state.armed) $(`btn-${mode}`).classList.add("armed");
  $("hint").textContent = state.armed ? text : "";
}

function creature() { return $("creature-select").value; }

function wire() {
  $("creature-select").onchange = () => select(creature());
  $("btn-retrieve").onclick = () => control("retrieve", { creature: creature(), object: $("object-select").value });
  $("btn-move").onclick = () => arm("move", `click where ${creature()} should go`);
  $("btn-add").onclick = () => arm("add", "click where the obstacle goes");
  for (const op of ["sleep", "wakeup", "kill", "restart"]) $(`btn-${op}`).onclick = () => control(op, { creature: creature() });
  $("btn-remove").onclick = () => control("remove", { name: $("object-select").value });
  $("btn-faults").onclick = () => control("faults", {
    loss: $("loss").value, latency: $("latency").value, dup: $("dup").value, reorder: $("reorder").value,
  });
  $("btn-robot").onclick = () => control("robot", { spec: $("robot").value });
  $("btn-partition").onclick = () => control("partition", {
    spec: $("partition").value, ticks: Number($("partition-ticks").value) || 0,
  });
  $("btn-heal").onclick = () => control("heal", {});
  for (const op of ["pause", "continue"]) $(`btn-${op}`).onclick = () => control(op, {});
  const c = $("area");
  c.onmousedown = pressed;
  c.onmousemove = moved;
  c.onmouseup = released;
  window.onresize = draw;
  $("btn-play").onclick = () => play(!state.playing);
  $("btn-back").onclick = () => { play(false); seek(shownTick() - 1); };
  $("btn-fwd").onclick = () => { play(false); seek(shownTick() + 1); };
  $("btn-first").onclick = () => { play(false); seek(state.replay ? state.replay.first : 0); };
  $("scrubber").oninput = () => { play(false); seek(Number($("scrubber").value)); };
  $("tick-input").onchange = () => { play(false); seek(Number($("tick-input").value)); };
}

function worldAt(ev) {
  if (!state.view) return null;
  const c = $("area"), r = c.getBoundingClientRect(), k = c.width / r.width;
  return [state.view.wx((ev.clientX - r.left) * k), state.view.wy((ev.clientY - r.top) * k)];
}

function hit(list, x, y, reach) {
  return list.find((o) => Math.hypot(o.x - x, o.y - y) <= reach(o)) || null;
}

function pressed(ev) {
  const at = worldAt(ev);
  if (!at || !state.scene) return;
  const [x, y] = at;
  if (state.armed === "move") { control("move", { creature: creature(), x, y }); arm(null); return; }
  if (state.armed === "add") {
    control("add_obstacle", { shape: $("shape").value, size: Number($("size").value), x, y });
    arm(null);
    return;
  }
  const slack = 6 / state.view.s;
  const b = hit(state.scene.bodies, x, y, (o) => o.radius + slack);
  if (b) { select(b.name); return; }
  const o = hit(state.scene.objects, x, y, (o) => o.size * (o.shape === "block" ? 1.2 : 1) + slack);
  if (o) {
    $("object-select").value = o.name;
    if (state.mode === "live") state.dragging = { name: o.name, size: o.size, to: null };
  }
}

function moved(ev) {
  if (!state.dragging) return;
  state.dragging.to = worldAt(ev);
  draw();
}

function released(ev) {
  const d = state.dragging;
  state.dragging = null;
  if (d && d.to) control("move_object", { name: d.name, x: d.to[0], y: d.to[1] });
  draw();
}

// ------------------------------------------------------------------ replay

function startReplay(r) {
  const s = $("scrubber");
  s.min = r.first; s.max = r.last; s.value = r.first;
  $("tick-input").min = r.first; $("tick-input").max = r.last;
  addEvents(r.events, false);
  fillViolations(r.violations);
  seek(r.first);
}

function shownTick() { return state.scene ? state.scene.tick : 0; }

function seek(tick) {
  if (!state.replay) return;
  const t = Math.max(state.replay.first, Math.min(state.replay.last, Math.round(tick)));
  send({ type: "seek", tick: t });
}

function replayShown(tick) {
  $("scrubber").value = tick;
  $("tick-input").value = tick;
  for (const li of document.querySelectorAll("#timeline li.now, #violations li.now")) li.classList.remove("now");
  for (const li of document.querySelectorAll(`#timeline li[data-tick="${tick}"], #violations li[data-tick="${tick}"]`)) li.classList.add("now");
  if (state.playing) {
    // The next step is asked for only once this one is shown: a slow page plays slower, never piles up.
    clearTimeout(playTimer);
    if (tick >= state.replay.last) { play(false); return; }
    playTimer = setTimeout(() => seek(tick + Number($("speed").value)), 1000 / REPLAY_HZ);
  }
}

// A replay competes with no run: it steps faster than a live page is sent scenes.
const REPLAY_HZ = 15;

function play(on) {
  state.playing = on;
  $("btn-play").textContent = on ? "pause" : "play";
  clearTimeout(playTimer);
  if (on) seek(shownTick() + Number($("speed").value));
}

window.coopView = { state, send, control, seek, play };
wire();
connect();
