// Drawing one scene on a canvas, in the paper's style: bodies and objects in black ink, with the
// rings, vision scans, RF messages and help episodes the paper's figures could only describe.
// `coop trace render` draws the same scene document with matplotlib (coop_actors/trace/draw.py).
"use strict";

const FADE = 12; // ticks a message line or scan stays visible (coop_actors/view/scene.py FADE)
const LOCATED_FADE = 3 * FADE;
const INK = "#111";
const FAMILY = { locate: "#1f5fbf", help: "#d2691e", chirp: "#999999", other: "#666666" };
const PATH = "#2a9d8f"; // legend.py PATH
const DROPPED = "#c0392b";
const SCAN = "#2e8b57";
const SONAR = "#444";
const TOW_RING = "#8e44ad";
const GAP = 3; // pixels between a body and its label (coop_actors/view/legend.py GAP)

// Where a w x h label of a body at pixel (px, py), rp pixels in radius, may start, best first
// (coop_actors/view/legend.py label_spots: the renders place labels the same way).
function labelSpots(px, py, rp, w, h) {
  const right = px + rp + GAP, left = px - rp - GAP - w;
  const above = py - rp - GAP, below = py + rp + GAP + h;
  return [[right, above], [right, below], [left, above], [left, below], [right, above - h - GAP], [left, below + h]];
}

const overlaps = (a, b) => a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3];

// The first spot at which the label covers nothing placed before it (the first spot if none is free).
function placeLabel(spots, w, h, placed) {
  const rects = spots.map(([x, y]) => [x, y - h, x + w, y]);
  return rects.find((r) => !placed.some((t) => overlaps(r, t))) || rects[0];
}

// The view transform: world units (y up) to canvas pixels (y down), the work area filling the canvas.
function makeView(canvas, radius) {
  const size = Math.min(canvas.width, canvas.height);
  const s = size / 2 / (radius * 1.08);
  return {
    s,
    px: (x) => canvas.width / 2 + x * s,
    py: (y) => canvas.height / 2 - y * s,
    wx: (px) => (px - canvas.width / 2) / s,
    wy: (py) => (canvas.height / 2 - py) / s,
  };
}

function toward(x, y, deg, dist) {
  const a = (deg * Math.PI) / 180;
  return [x + dist * Math.cos(a), y + dist * Math.sin(a)];
}

function line(ctx, v, x1, y1, x2, y2) {
  ctx.beginPath();
  ctx.moveTo(v.px(x1), v.py(y1));
  ctx.lineTo(v.px(x2), v.py(y2));
  ctx.stroke();
}

function circle(ctx, v, x, y, r) {
  ctx.beginPath();
  ctx.arc(v.px(x), v.py(y), Math.max(1, r * v.s), 0, 2 * Math.PI);
}

function label(ctx, v, text, x, y, dx, dy, font) {
  ctx.font = font || "11px Georgia, serif";
  ctx.fillText(text, v.px(x) + dx, v.py(y) + dy);
}

function drawObjects(ctx, v, scene, dragging, placed) {
  ctx.strokeStyle = INK;
  ctx.lineWidth = 1.2;
  for (const o of scene.objects) {
    const ghost = dragging && dragging.name === o.name;
    ctx.globalAlpha = ghost ? 0.35 : 1;
    ctx.fillStyle = o.held_by ? "#ddd" : "#fff";
    if (o.shape === "cylinder") {
      circle(ctx, v, o.x, o.y, o.size);
    } else {
      ctx.beginPath();
      o.outline.forEach(([x, y], i) => (i ? ctx.lineTo(v.px(x), v.py(y)) : ctx.moveTo(v.px(x), v.py(y))));
      ctx.closePath();
    }
    ctx.fill();
    ctx.stroke();
    ctx.fillStyle = INK;
    ctx.textAlign = "center";
    label(ctx, v, o.name, o.x, o.y - o.size, 0, 12, "10px Georgia, serif");
    ctx.textAlign = "left";
    const w = ctx.measureText(o.name).width;
    placed.push([v.px(o.x) - w / 2, v.py(o.y - o.size) + 2, v.px(o.x) + w / 2, v.py(o.y - o.size) + 12]);
    placed.push([v.px(o.x - o.size), v.py(o.y + o.size), v.px(o.x + o.size), v.py(o.y - o.size)]);
  }
  ctx.globalAlpha = 1;
  if (dragging && dragging.to) {
    ctx.setLineDash([4, 3]);
    circle(ctx, v, dragging.to[0], dragging.to[1], dragging.size);
    ctx.stroke();
    ctx.setLineDash([]);
  }
}

function drawTrails(ctx, v, scene) {
  ctx.strokeStyle = "#888";
  ctx.lineWidth = 0.8;
  ctx.setLineDash([1, 3]);
  for (const pts of Object.values(scene.trails)) {
    if (pts.length < 2) continue;
    ctx.beginPath();
    pts.forEach(([x, y], i) => (i ? ctx.lineTo(v.px(x), v.py(y)) : ctx.moveTo(v.px(x), v.py(y))));
    ctx.stroke();
  }
  ctx.setLineDash([]);
}

function drawRings(ctx, v, scene, selected) {
  for (const b of scene.bodies) {
    ctx.strokeStyle = "#bbb";
    ctx.lineWidth = 0.6;
    ctx.setLineDash([2, 3]);
    if (b.name === selected || b.ring) {
      circle(ctx, v, b.x, b.y, b.ring_range);
      ctx.stroke();
    }
    ctx.setLineDash([]);
    for (const [ping, colour] of [[b.ring, SONAR], [b.tow, TOW_RING]]) {
      if (!ping) continue;
      const [hx, hy] = toward(b.x, b.y, ping.angle, ping.distance);
      ctx.strokeStyle = colour;
      ctx.lineWidth = 1.4;
      line(ctx, v, b.x, b.y, hx, hy);
      ctx.fillStyle = colour;
      ctx.fillRect(v.px(hx) - 2, v.py(hy) - 2, 4, 4);
    }
  }
}

function drawMessages(ctx, v, scene, where) {
  for (const m of scene.messages) {
    const a = where[m.from], b = where[m.to];
    if (!a || !b) continue;
    const fade = m.age < 0 ? 1 : Math.max(0, 1 - m.age / FADE);
    ctx.globalAlpha = fade * (m.overheard ? 0.3 : 0.95);
    ctx.strokeStyle = m.dropped ? DROPPED : FAMILY[m.family] || FAMILY.other;
    ctx.lineWidth = m.overheard ? 0.8 : 1.8;
    if (m.dropped) {
      // Lost on the way: half a line, and a cross where it ended.
      const mx = (a.x + b.x) / 2, my = (a.y + b.y) / 2;
      ctx.setLineDash([4, 3]);
      line(ctx, v, a.x, a.y, mx, my);
      ctx.setLineDash([]);
      const d = 4;
      ctx.beginPath();
      ctx.moveTo(v.px(mx) - d, v.py(my) - d); ctx.lineTo(v.px(mx) + d, v.py(my) + d);
      ctx.moveTo(v.px(mx) - d, v.py(my) + d); ctx.lineTo(v.px(mx) + d, v.py(my) - d);
      ctx.stroke();
    } else if (m.age < 0) {
      // Still in flight (latency or held back): a dot on its way.
      const first = Math.min(...m.due);
      const f = Math.min(1, Math.max(0, (scene.tick - m.sent) / Math.max(1, first - m.sent)));
      ctx.setLineDash([2, 4]);
      line(ctx, v, a.x, a.y, b.x, b.y);
      ctx.setLineDash([]);
      ctx.fillStyle = ctx.strokeStyle;
      ctx.beginPath();
      ctx.arc(v.px(a.x + (b.x - a.x) * f), v.py(a.y + (b.y - a.y) * f), 3, 0, 2 * Math.PI);
      ctx.fill();
    } else {
      line(ctx, v, a.x, a.y, b.x, b.y);
    }
  }
  ctx.globalAlpha = 1;
}

function drawScans(ctx, v, scene, where, objects) {
  ctx.lineWidth = 1.2;
  for (const s of scene.scans) {
    const me = where[s.creature];
    if (!me) continue;
    ctx.globalAlpha = Math.max(0.15, 1 - s.age / FADE);
    ctx.setLineDash([6, 3]);
    if (s.found) {
      ctx.strokeStyle = SCAN;
      line(ctx, v, me.x, me.y, s.x, s.y);
    }
    ctx.strokeStyle = DROPPED;
    for (const name of s.obstructed_by) {
      const o = objects[name];
      if (o) line(ctx, v, me.x, me.y, o.x, o.y);
    }
    ctx.setLineDash([]);
  }
  ctx.globalAlpha = 1;
  ctx.strokeStyle = FAMILY.locate;
  for (const l of scene.located) {
    if (l.x === null || l.y === null) continue;
    ctx.globalAlpha = Math.max(0.15, 1 - l.age / LOCATED_FADE);
    circle(ctx, v, l.x, l.y, 6 / v.s + 4);
    ctx.stroke();
    const b = l.by && where[l.by]; // the beacon that saw it: its line of sight, as the locate answer says
    if (b) {
      ctx.setLineDash([6, 3]);
      line(ctx, v, b.x, b.y, l.x, l.y);
      ctx.setLineDash([]);
    }
  }
  ctx.globalAlpha = 1;
}

function drawHelp(ctx, v, scene, where) {
  ctx.strokeStyle = FAMILY.help;
  for (const e of scene.help) {
    const r = where[e.requester];
    if (!r) continue;
    ctx.lineWidth = 3;
    circle(ctx, v, r.x, r.y, r.radius + 5 / v.s + 2);
    ctx.stroke();
    if (e.x !== null && e.y !== null) {
      ctx.lineWidth = 1.5;
      const d = 5;
      ctx.beginPath();
      ctx.moveTo(v.px(e.x) - d, v.py(e.y)); ctx.lineTo(v.px(e.x) + d, v.py(e.y));
      ctx.moveTo(v.px(e.x), v.py(e.y) - d); ctx.lineTo(v.px(e.x), v.py(e.y) + d);
      ctx.stroke();
    }
    const h = e.helper && where[e.helper];
    if (h) {
      ctx.lineWidth = 1.5;
      ctx.setLineDash([8, 4]);
      line(ctx, v, h.x, h.y, r.x, r.y);
      ctx.setLineDash([]);
      circle(ctx, v, h.x, h.y, h.radius + 3 / v.s + 1);
      ctx.stroke();
    }
  }
}

function drawBodies(ctx, v, scene, selected, objects, placed) {
  for (const b of scene.bodies) { // no label covers a creature
    const rp = b.radius * v.s;
    placed.push([v.px(b.x) - rp, v.py(b.y) - rp, v.px(b.x) + rp, v.py(b.y) + rp]);
  }
  for (const b of scene.bodies) {
    if (b.holding && objects[b.holding]) {
      const o = objects[b.holding];
      ctx.strokeStyle = INK;
      ctx.lineWidth = 1;
      ctx.setLineDash([4, 3]);
      line(ctx, v, b.x, b.y, o.x, o.y);
      ctx.setLineDash([]);
    }
    ctx.lineWidth = 1;
    ctx.strokeStyle = INK;
    ctx.fillStyle = b.alive ? INK : "#fff";
    circle(ctx, v, b.x, b.y, b.radius);
    ctx.fill();
    ctx.stroke();
    if (b.kind === "beacon") {
      ctx.strokeStyle = "#fff";
      const d = Math.max(2, b.radius * v.s * 0.6);
      ctx.beginPath();
      ctx.moveTo(v.px(b.x) - d, v.py(b.y)); ctx.lineTo(v.px(b.x) + d, v.py(b.y));
      ctx.moveTo(v.px(b.x), v.py(b.y) - d); ctx.lineTo(v.px(b.x), v.py(b.y) + d);
      ctx.stroke();
    }
    ctx.strokeStyle = INK;
    ctx.lineWidth = 1.2;
    const [hx, hy] = toward(b.x, b.y, b.heading, 1.7 * b.radius);
    line(ctx, v, b.x, b.y, hx, hy);
    if (b.arm) {
      const [ax, ay] = toward(b.x, b.y, b.arm_dir, b.radius);
      const [ex, ey] = toward(b.x, b.y, b.arm_dir, b.reach);
      ctx.lineWidth = 2.5;
      line(ctx, v, ax, ay, ex, ey);
    }
    if (b.name === selected) {
      ctx.strokeStyle = "#1f5fbf";
      ctx.lineWidth = 2;
      circle(ctx, v, b.x, b.y, b.radius + 8 / v.s + 3);
      ctx.stroke();
    }
    ctx.fillStyle = INK;
    const tag = b.name + (b.asleep ? " z" : "") + (b.alive ? "" : " (gone)");
    ctx.font = "12px Georgia, serif";
    const w = ctx.measureText(tag).width, h = 12;
    const r = placeLabel(labelSpots(v.px(b.x), v.py(b.y), b.radius * v.s, w, h), w, h, placed);
    placed.push(r);
    ctx.fillText(tag, r[0], r[3]);
  }
}

// Draw a whole scene; `ui` carries what only the page knows (the selected creature, an object being dragged).
// A map-guided creature's last planned path: from where it stands through its corners to its goal.
function drawPaths(ctx, v, scene, where) {
  ctx.strokeStyle = PATH;
  ctx.fillStyle = PATH;
  ctx.lineWidth = 1.3;
  for (const p of scene.paths || []) {
    const b = where[p.creature];
    if (!b || !p.points.length) continue;
    ctx.setLineDash([3, 2]);
    ctx.beginPath();
    ctx.moveTo(v.px(b.x), v.py(b.y));
    for (const [x, y] of p.points) ctx.lineTo(v.px(x), v.py(y));
    ctx.stroke();
    ctx.setLineDash([]);
    for (const [x, y] of p.points) {
      ctx.beginPath();
      ctx.arc(v.px(x), v.py(y), 2, 0, 2 * Math.PI);
      ctx.fill();
    }
  }
}

function drawScene(canvas, scene, ui) {
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  if (!scene) return null;
  const v = makeView(canvas, scene.radius);
  const where = Object.fromEntries(scene.bodies.map((b) => [b.name, b]));
  const objects = Object.fromEntries(scene.objects.map((o) => [o.name, o]));
  ctx.strokeStyle = INK;
  ctx.lineWidth = 1.5;
  circle(ctx, v, 0, 0, scene.radius);
  ctx.stroke();
  drawTrails(ctx, v, scene);
  const placed = []; // what a label must not cover, in pixels: labels, bodies and objects drawn so far
  drawObjects(ctx, v, scene, ui.dragging, placed);
  drawRings(ctx, v, scene, ui.selected);
  drawScans(ctx, v, scene, where, objects);
  drawMessages(ctx, v, scene, where);
  drawHelp(ctx, v, scene, where);
  drawPaths(ctx, v, scene, where);
  drawBodies(ctx, v, scene, ui.selected, objects, placed);
  ctx.fillStyle = INK;
  const when = scene.tick === null ? "before the first tick" : `tick ${scene.tick}`;
  label(ctx, v, when, -scene.radius * 1.06, scene.radius * 1.02, 0, 0, "13px Georgia, serif");
  return v;
}

// One legend swatch: the mark as the scene draws it (coop_actors/view/legend.py LEGEND, sent in the hello).
function drawSwatch(canvas, m) {
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, y = h / 2;
  ctx.strokeStyle = m.colour;
  ctx.fillStyle = m.colour;
  ctx.lineWidth = m.width;
  ctx.setLineDash(m.dash);
  ctx.beginPath();
  ctx.moveTo(2, y);
  ctx.lineTo(w - 2, y);
  ctx.stroke();
  ctx.setLineDash([]);
  const cx = w / 2;
  if (m.end === "body" || m.end === "beacon") {
    ctx.beginPath(); ctx.arc(cx, y, 5, 0, 2 * Math.PI); ctx.fill();
    if (m.end === "beacon") {
      ctx.strokeStyle = "#fff"; ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(cx - 3, y); ctx.lineTo(cx + 3, y); ctx.moveTo(cx, y - 3); ctx.lineTo(cx, y + 3); ctx.stroke();
    }
  } else if (m.end === "square") ctx.fillRect(w - 6, y - 2, 4, 4);
  else if (m.end === "dot") { ctx.beginPath(); ctx.arc(cx, y, 3, 0, 2 * Math.PI); ctx.fill(); }
  else if (m.end === "cross") {
    ctx.beginPath(); ctx.moveTo(cx - 4, y - 4); ctx.lineTo(cx + 4, y + 4); ctx.moveTo(cx - 4, y + 4); ctx.lineTo(cx + 4, y - 4); ctx.stroke();
  } else if (m.end === "ring") { ctx.lineWidth = 2; ctx.beginPath(); ctx.arc(cx, y, 5, 0, 2 * Math.PI); ctx.stroke(); }
}
