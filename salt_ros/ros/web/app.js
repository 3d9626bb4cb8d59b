// salt_ros operator page: plain JS and canvas, talking to the web_interface node over /ws.
// The protocol is in docs/web.md. Everything the server sends is shown with textContent.
"use strict";

const COLORS = {
  free: "#fbfbfc",
  wall: "#4a4f57",
  goalLine: "#8a93a3",
  trail: "#1f6feb",
  car: "#d9480f",
  requested: "#e67700",
  proposed: "#2b8a3e",
  active: "#1f6feb",
  table: "#efe6d8",
};

const view = {
  hello: null,
  state: null,
  episode: -1,
  trail: [],
  requested: null, // the goal of the newest decision (or request sent)
  proposed: null,
  active: null,
  suggestion: null, // the newest decision shown in the card
  answered: {}, // request_id -> response
  outcomes: [],
  selectedObject: null,
  valueMap: null,
  monitor: null,
};

const $ = (id) => document.getElementById(id);
let socket = null;

function fmt(v, digits = 4) {
  if (v === null || v === undefined) return "n/a";
  const s = v.toFixed(digits);
  return v >= 0 ? "+" + s : s;
}

function goalText(g) {
  if (!g) return "\u2013";
  if (g.kind === "discrete") return g.object_id || "(none)";
  return `(${g.x === null ? "?" : g.x.toFixed(2)}, ${g.y === null ? "?" : g.y.toFixed(2)})`;
}

function log(text) {
  const li = document.createElement("li");
  li.textContent = `${new Date().toLocaleTimeString()}  ${text}`;
  const ul = $("log");
  ul.prepend(li);
  while (ul.children.length > 60) ul.lastChild.remove();
}

// ------------------------------------------------------------------ geometry
// The scene says which world axis points right and which up on the screen ("x", "-y", ...).
function screenAxis(spec, bounds) {
  const ax = spec.replace("-", "");
  const [lo, hi] = ax === "x" ? [bounds[0], bounds[2]] : [bounds[1], bounds[3]];
  return { ax, neg: spec.startsWith("-"), lo, hi };
}

function sceneFrame(canvas) {
  const s = view.hello.scene;
  const w = canvas.clientWidth || canvas.width;
  const h = canvas.clientHeight || canvas.height;
  const screen = s.screen || { right: "x", up: "y" };
  const R = screenAxis(screen.right, s.bounds);
  const U = screenAxis(screen.up, s.bounds);
  const frac = (a, v) => (a.neg ? (a.hi - v) / (a.hi - a.lo) : (v - a.lo) / (a.hi - a.lo));
  const unfrac = (a, t) => (a.neg ? a.hi - t * (a.hi - a.lo) : a.lo + t * (a.hi - a.lo));
  return {
    toPx: (x, y) => {
      const c = { x, y };
      return [frac(R, c[R.ax]) * w, (1 - frac(U, c[U.ax])) * h];
    },
    toWorld: (px, py) => {
      const c = {};
      c[R.ax] = unfrac(R, px / w);
      c[U.ax] = unfrac(U, 1 - py / h);
      return [c.x, c.y];
    },
    scale: w / (R.hi - R.lo),
    w,
    h,
  };
}

function context(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || canvas.width;
  const h = canvas.clientHeight || canvas.height;
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return ctx;
}

function drawWalls(ctx, f, outlineOnly) {
  const walls = view.hello.scene.walls || [];
  for (const [ax, ay, bx, by] of walls) {
    const [px0, py0] = f.toPx(ax, by);
    const [px1, py1] = f.toPx(bx, ay);
    if (outlineOnly) {
      ctx.strokeStyle = "#222";
      ctx.lineWidth = 1;
      ctx.strokeRect(px0, py0, px1 - px0, py1 - py0);
      ctx.fillStyle = "rgba(60,64,72,0.55)";
    } else {
      ctx.fillStyle = COLORS.wall;
    }
    ctx.fillRect(px0, py0, px1 - px0, py1 - py0);
  }
  return walls.length;
}

function drawGoalCircle(ctx, f, g, color, filled, dashed) {
  if (!g || g.x === null || g.y === null) return;
  const s = view.hello.scene;
  const [px, py] = f.toPx(g.x, g.y);
  ctx.beginPath();
  ctx.arc(px, py, s.goal_radius * f.scale, 0, 2 * Math.PI);
  ctx.setLineDash(dashed ? [5, 4] : []);
  ctx.lineWidth = 2.5;
  ctx.strokeStyle = color;
  if (filled) {
    ctx.fillStyle = color + "40";
    ctx.fill();
  }
  ctx.stroke();
  ctx.setLineDash([]);
}

function drawCar(ctx, f, x, y, phi, size) {
  // Heading phi is measured from +y towards +x: direction (sin phi, cos phi).
  const [px, py] = f.toPx(x, y);
  const dx = Math.sin(phi);
  const dy = -Math.cos(phi); // screen y points down
  const L = size;
  const W = size * 0.6;
  ctx.beginPath();
  ctx.moveTo(px + dx * L, py + dy * L);
  ctx.lineTo(px - dx * L * 0.6 - dy * W, py - dy * L * 0.6 + dx * W);
  ctx.lineTo(px - dx * L * 0.6 + dy * W, py - dy * L * 0.6 - dx * W);
  ctx.closePath();
  ctx.fillStyle = COLORS.car;
  ctx.fill();
  ctx.lineWidth = 1.5;
  ctx.strokeStyle = "#fff";
  ctx.stroke();
}

function drawGripper(ctx, f, st, robot) {
  const e = robot.index;
  const [px, py] = f.toPx(st[e.x], st[e.y]);
  const closed = Math.min(st[robot.fingers[0]], st[robot.fingers[1]]) > 0.5;
  ctx.strokeStyle = "#111";
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(px - 9, py);
  ctx.lineTo(px + 9, py);
  ctx.moveTo(px, py - 9);
  ctx.lineTo(px, py + 9);
  ctx.stroke();
  ctx.beginPath();
  ctx.arc(px, py, 6, 0, 2 * Math.PI);
  if (closed) {
    ctx.fillStyle = "#111";
    ctx.fill();
  }
  ctx.stroke();
  return closed;
}

// The robot as the scene names its shape, at state st; returns the pose text.
function drawRobot(ctx, f, st, sizeScale) {
  const robot = view.hello.scene.robot;
  if (!robot || !st) return "";
  const i = robot.index;
  if (robot.shape === "car") {
    drawCar(ctx, f, st[i.x], st[i.y], st[i.phi], (robot.size || 0.3) * sizeScale * f.scale);
    return (
      `car at x = ${st[i.x].toFixed(2)} m, y = ${st[i.y].toFixed(2)} m, ` +
      `\u03c6 = ${((st[i.phi] * 180) / Math.PI).toFixed(1)}\u00b0`
    );
  }
  if (robot.shape === "gripper") {
    const closed = drawGripper(ctx, f, st, robot);
    return (
      `end effector at (${st[i.x].toFixed(3)}, ${st[i.y].toFixed(3)}, ${st[i.z].toFixed(3)}) m, ` +
      `gripper ${closed ? "closed" : "open"}`
    );
  }
  // Any other shape: a dot at its position.
  const [px, py] = f.toPx(st[i.x], st[i.y]);
  ctx.beginPath();
  ctx.arc(px, py, 6, 0, 2 * Math.PI);
  ctx.fillStyle = COLORS.car;
  ctx.fill();
  return `robot at (${st[i.x].toFixed(2)}, ${st[i.y].toFixed(2)}) m`;
}

function rgbaCss(rgba, alpha) {
  const [r, g, b] = rgba.map((c) => Math.round(c * 255));
  return `rgba(${r},${g},${b},${alpha})`;
}

function drawObjects(ctx, f, st) {
  const s = view.hello.scene;
  const reqId = view.requested && view.requested.object_id;
  const propId = view.proposed && view.proposed.object_id;
  const actId = view.active && view.active.object_id;
  ctx.font = "12px system-ui, sans-serif";
  let drawn = 0;
  for (const o of s.objects || []) {
    const x = st ? st[o.index.x] : o.home[0];
    const y = st ? st[o.index.y] : o.home[1];
    const z = st ? st[o.index.z] : o.rest_z;
    const [px, py] = f.toPx(x, y);
    const r = o.radius * f.scale;
    ctx.beginPath();
    ctx.arc(px, py, r, 0, 2 * Math.PI);
    ctx.fillStyle = rgbaCss(o.rgba, 0.9);
    ctx.fill();
    const rings = [
      [actId, COLORS.active, [], 10],
      [propId, COLORS.proposed, [], 6],
      [reqId, COLORS.requested, [5, 4], 14],
      [view.selectedObject, "#111", [2, 3], 18],
    ];
    for (const [id, color, dash, pad] of rings) {
      if (id !== o.id) continue;
      ctx.beginPath();
      ctx.arc(px, py, r + pad, 0, 2 * Math.PI);
      ctx.setLineDash(dash);
      ctx.lineWidth = 3;
      ctx.strokeStyle = color;
      ctx.stroke();
      ctx.setLineDash([]);
    }
    ctx.fillStyle = "#1d2330";
    const lift = z - o.rest_z;
    ctx.fillText(
      o.id + (lift > 0.01 ? ` (lifted ${(lift * 100).toFixed(0)} cm)` : ""),
      px + r + 4,
      py + 4,
    );
    drawn++;
  }
  return drawn;
}

// ------------------------------------------------------------------ scene
// One drawing for every task: the layers the scene declares, in order.
function drawScene(canvas) {
  const s = view.hello.scene;
  const f = sceneFrame(canvas);
  const ctx = context(canvas);
  ctx.fillStyle = COLORS[s.background] || COLORS.free;
  ctx.fillRect(0, 0, f.w, f.h);
  if (s.grid) {
    ctx.strokeStyle = "#eceef2";
    ctx.lineWidth = 1;
    for (let v = Math.ceil(s.bounds[0] / s.grid) * s.grid; v <= s.bounds[2]; v += s.grid) {
      const [gx, gy] = f.toPx(v, v);
      ctx.beginPath();
      ctx.moveTo(gx, 0);
      ctx.lineTo(gx, f.h);
      ctx.moveTo(0, gy);
      ctx.lineTo(f.w, gy);
      ctx.stroke();
    }
  }
  if (s.walls) canvas.dataset.walls = String(drawWalls(ctx, f, false));
  for (const d of s.discs || []) {
    // Round obstacles.
    const [px, py] = f.toPx(d.x, d.y);
    ctx.beginPath();
    ctx.arc(px, py, d.radius * f.scale, 0, 2 * Math.PI);
    ctx.fillStyle = COLORS.wall;
    ctx.fill();
  }
  if (s.note) {
    ctx.fillStyle = "#6b7280";
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(s.note, 8, f.h - 8);
  }
  if (s.goal_line) {
    // The goals this task accepts: (goal_line.x, y) with y in goal_line.y.
    const [lx, ly0] = f.toPx(s.goal_line.x, s.goal_line.y[0]);
    const [, ly1] = f.toPx(s.goal_line.x, s.goal_line.y[1]);
    ctx.setLineDash([6, 5]);
    ctx.strokeStyle = COLORS.goalLine;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(lx, ly0);
    ctx.lineTo(lx, ly1);
    ctx.stroke();
    ctx.setLineDash([]);
  }
  if (s.goal_radius) {
    drawGoalCircle(ctx, f, view.requested, COLORS.requested, false, true);
    drawGoalCircle(ctx, f, view.proposed, COLORS.proposed, true, false);
    drawGoalCircle(ctx, f, view.active, COLORS.active, false, false);
  }
  const st = view.state ? view.state.state : null;
  if (s.objects) canvas.dataset.objects = String(drawObjects(ctx, f, st));
  if (view.trail.length > 1) {
    ctx.strokeStyle = COLORS.trail;
    ctx.lineWidth = 2;
    ctx.beginPath();
    view.trail.forEach(([x, y], i) => {
      const [px, py] = f.toPx(x, y);
      if (i === 0) ctx.moveTo(px, py);
      else ctx.lineTo(px, py);
    });
    ctx.stroke();
  }
  if (st && s.robot) {
    const pose = drawRobot(ctx, f, st, 1);
    // Its drawn pose for tests: x, y and the heading (or the height) where the state has one.
    const i = s.robot.index;
    const third = i.phi !== undefined ? i.phi : i.z;
    canvas.dataset.car = [i.x, i.y, third]
      .filter((k) => k !== undefined)
      .map((k) => st[k].toFixed(3))
      .join(",");
    $("pose").textContent = pose + (view.state.done ? " (episode over)" : "");
  }
}

let drawPending = false;
function redraw() {
  if (drawPending || !view.hello) return;
  drawPending = true;
  requestAnimationFrame(() => {
    drawPending = false;
    const canvas = $("scene");
    drawScene(canvas);
    drawMaps();
  });
}

// ------------------------------------------------------------------ value maps
function decodeFloats(b64) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Float32Array(bytes.buffer);
}

function valueColor(v, neg, pos) {
  // Diverging: white at 0, blue below (scaled by the lowest V), red above (by the highest).
  const t = Math.pow(Math.min(1, v <= 0 ? -v / neg : v / pos), 0.7);
  const [r, g, b] = v <= 0 ? [33, 102, 172] : [178, 24, 43];
  return [255 + (r - 255) * t, 255 + (g - 255) * t, 255 + (b - 255) * t];
}

function drawMaps() {
  const vm = view.valueMap;
  for (const label of ["requested", "proposed"]) {
    const canvas = $(`map-${label}`);
    const caption = $(`map-${label}-caption`);
    const ctx = context(canvas);
    const w = canvas.clientWidth || 260;
    const h = canvas.clientHeight || 260;
    ctx.fillStyle = "#f0f1f3";
    ctx.fillRect(0, 0, w, h);
    const m = vm && vm.maps.find((mm) => mm.label === label);
    if (!m) {
      canvas.dataset.rendered = "0";
      caption.textContent = `${label} goal: none`;
      continue;
    }
    if (!m.values) {
      canvas.dataset.rendered = "0";
      caption.textContent = `${label} goal ${goalText(m.goal)}: ${m.why}`;
      continue;
    }
    if (!m.decoded) m.decoded = decodeFloats(m.values);
    const n = vm.n;
    const vals = m.decoded;
    const drawn = vm.maps.filter((mm) => mm.values);
    const neg = Math.max(1e-6, ...drawn.map((mm) => -mm.min));
    const pos = Math.max(1e-6, ...drawn.map((mm) => mm.max));
    const img = new ImageData(n, n);
    const tau = vm.approve === null || vm.approve === undefined ? 0 : vm.approve;
    for (let j = 0; j < n; j++) {
      for (let i = 0; i < n; i++) {
        const v = vals[j * n + i];
        const safe = v <= tau;
        const edge =
          (i + 1 < n && vals[j * n + i + 1] <= tau !== safe) ||
          (j + 1 < n && vals[(j + 1) * n + i] <= tau !== safe);
        const [r, g, b] = edge ? [0, 0, 0] : valueColor(v, neg, pos);
        const k = ((n - 1 - j) * n + i) * 4; // row j is y_j: flip so +y is up
        img.data[k] = r;
        img.data[k + 1] = g;
        img.data[k + 2] = b;
        img.data[k + 3] = 255;
      }
    }
    const off = document.createElement("canvas");
    off.width = n;
    off.height = n;
    off.getContext("2d").putImageData(img, 0, 0);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(off, 0, 0, w, h);
    const f = sceneFrame(canvas);
    drawWalls(ctx, f, true);
    drawGoalCircle(ctx, f, m.goal, label === "requested" ? COLORS.requested : COLORS.proposed);
    drawRobot(ctx, f, vm.at, 1.4); // the state the map holds fixed
    canvas.dataset.rendered = "1";
    canvas.dataset.goal = goalText(m.goal);
    caption.textContent =
      `${label} goal ${goalText(m.goal)}: V from ${fmt(m.min, 2)} to ${fmt(m.max, 2)}` +
      ` (${vm.n}\u00d7${vm.n}, ${vm.ms.toFixed(0)} ms)`;
  }
  if (vm) $("map-phi").textContent = vm.caption;
}

// ------------------------------------------------------------------ suggestion card
function showSuggestion(s) {
  view.suggestion = s;
  const card = $("suggestion");
  card.dataset.requestId = s.request_id;
  card.dataset.status = s.status;
  $("sg-id").textContent = s.request_id;
  const badge = $("sg-status");
  badge.textContent = s.status;
  badge.className = `badge ${s.status}`;
  $("sg-requested-goal").textContent = goalText(s.requested);
  $("sg-requested-value").textContent = fmt(s.requested_value);
  $("sg-proposed-goal").textContent = goalText(s.proposed);
  $("sg-proposed-value").textContent = s.proposed ? fmt(s.proposed_value) : "\u2013";
  $("sg-distance").textContent = s.distance === null ? "\u2013" : s.distance.toFixed(3);
  $("sg-candidates").textContent = `${s.candidates_evaluated} candidates evaluated`;
  $("sg-reason").textContent = s.reason;
  const r = view.answered[s.request_id];
  $("sg-response").textContent = r
    ? `${r.accept ? "accepted" : "rejected"}: ${r.ok ? "" : "refused: "}${r.message}`
    : s.status === "ALTERNATIVE"
      ? "the proposed goal awaits your answer"
      : "";
  updateButtons();
}

function updateButtons() {
  const s = view.suggestion;
  const open =
    s && s.status === "ALTERNATIVE" && !view.answered[s.request_id] && socket && socket.ready;
  $("accept").disabled = !open;
  $("reject").disabled = !open;
}

function answer(accept) {
  const s = view.suggestion;
  if (!s) return;
  $("accept").disabled = true;
  $("reject").disabled = true;
  $("sg-response").textContent = accept ? "accepting\u2026" : "rejecting\u2026";
  send({ type: "respond", request_id: s.request_id, accept });
}

function addDecision(s) {
  const li = document.createElement("li");
  li.dataset.requestId = s.request_id;
  li.dataset.status = s.status;
  const b = document.createElement("span");
  b.className = `badge ${s.status}`;
  b.textContent = s.status;
  li.append(b, ` ${s.request_id}: ${goalText(s.requested)} V=${fmt(s.requested_value)}`);
  if (s.proposed && s.status === "ALTERNATIVE") {
    li.append(` \u2192 ${goalText(s.proposed)} V=${fmt(s.proposed_value)}`);
  }
  li.title = s.reason;
  $("decisions").prepend(li);
  while ($("decisions").children.length > 50) $("decisions").lastChild.remove();
}

function addOutcome(o) {
  const li = document.createElement("li");
  li.dataset.requestId = o.request_id;
  li.dataset.outcome = o.outcome;
  const b = document.createElement("span");
  b.className = `badge ${o.outcome}`;
  b.textContent = o.outcome;
  li.append(b, ` ${o.request_id} ${goalText(o.goal)} after ${o.steps} steps: ${o.reason}`);
  $("outcomes").prepend(li);
  while ($("outcomes").children.length > 50) $("outcomes").lastChild.remove();
}

function showDiagnostics(d) {
  const body = $("diagnostics").tBodies[0];
  let row = [...body.rows].find((r) => r.dataset.name === d.name);
  if (!row) {
    row = body.insertRow();
    row.dataset.name = d.name;
    row.insertCell();
    row.insertCell();
    row.insertCell();
    const rows = [...body.rows].sort((a, b) => a.dataset.name.localeCompare(b.dataset.name));
    rows.forEach((r) => body.appendChild(r));
  }
  row.dataset.level = d.level_name;
  const [c0, c1, c2] = row.cells;
  c0.textContent = "";
  const b = document.createElement("span");
  b.className = `badge ${d.level_name}`;
  b.textContent = d.level_name;
  c0.append(b);
  c1.textContent = d.name.replace(/^salt_ros\//, "");
  c2.textContent = d.message;
  const kv = document.createElement("div");
  kv.className = "kv";
  kv.textContent = Object.entries(d.values)
    .map(([k, v]) => `${k}=${v}`)
    .join("  ");
  c2.append(kv);
}

// ------------------------------------------------------------------ goals from the page
function requestGoal(extra) {
  send({ type: "goal", intent: $("intent").value, ...extra });
}

function onSceneClick(ev) {
  if (!view.hello) return;
  const canvas = $("scene");
  const rect = canvas.getBoundingClientRect();
  const f = sceneFrame(canvas);
  // The drawing starts inside the canvas's border (clientLeft, clientTop).
  const [x, y] = f.toWorld(
    ev.clientX - rect.left - canvas.clientLeft,
    ev.clientY - rect.top - canvas.clientTop,
  );
  const s = view.hello.scene;
  if (view.hello.goals !== "discrete") {
    requestGoal(clickedGoal(x, y));
    return;
  }
  let best = null;
  for (const o of s.objects || []) {
    const st = view.state ? view.state.state : null;
    const ox = st ? st[o.index.x] : o.home[0];
    const oy = st ? st[o.index.y] : o.home[1];
    const d = Math.hypot(ox - x, oy - y);
    if (d < o.radius + 0.05 && (!best || d < best.d)) best = { id: o.id, d };
  }
  if (best) selectObject(best.id);
}

// A continuous goal from a click, to the centimetre: on the goal line only its height counts.
function clickedGoal(x, y) {
  const line = view.hello.scene.goal_line;
  const cm = (v) => Math.round(v * 100) / 100;
  return line ? { x: line.x, y: cm(y) } : { x: cm(x), y: cm(y) };
}

function onSceneMove(ev) {
  if (!view.hello || view.hello.goals === "discrete") return;
  const canvas = $("scene");
  const rect = canvas.getBoundingClientRect();
  const [x, y] = sceneFrame(canvas).toWorld(
    ev.clientX - rect.left - canvas.clientLeft,
    ev.clientY - rect.top - canvas.clientTop,
  );
  const g = clickedGoal(x, y);
  canvas.title = `click: request (${g.x}, ${g.y.toFixed(2)})`;
}

function selectObject(id) {
  view.selectedObject = id;
  for (const b of $("objects").children) b.classList.toggle("selected", b.dataset.id === id);
  $("request-object").disabled = !id;
  redraw();
}

function setUpGoalForm(h) {
  const objs = $("objects");
  objs.textContent = "";
  $("maps-card").hidden = !h.value_map;
  if (h.goals !== "discrete") {
    const line = h.scene.goal_line;
    $("goal-help").textContent = line
      ? `Click the scene to request a goal: goals are (${line.x}, y) with y in ` +
        `[${line.y[0]}, ${line.y[1]}] m (the dashed line); the click's height sets y.`
      : "Click the scene to request the goal there.";
    objs.hidden = true;
    $("request-object").hidden = true;
    return;
  }
  $("goal-help").textContent =
    "Pick an object (a button or a click on it), describe what it is for, then Request.";
  $("scene-legend").textContent =
    "rings: orange dashed requested, green proposed, blue being lifted, black dotted picked; " +
    "cross: the end effector (filled: gripper closed)";
  objs.hidden = false;
  $("request-object").hidden = false;
  for (const id of h.objects) {
    const b = document.createElement("button");
    b.textContent = id;
    b.dataset.id = id;
    b.addEventListener("click", () => selectObject(id));
    objs.append(b);
  }
  selectObject(null);
}

// ------------------------------------------------------------------ messages
const handlers = {
  hello(m) {
    view.hello = m;
    // A (re)connection replays the recent events: start the lists afresh.
    view.suggestion = null;
    view.answered = {};
    $("decisions").textContent = "";
    $("outcomes").textContent = "";
    view.trail = m.trail.slice();
    view.episode = m.episode;
    $("task").textContent = `task: ${m.task} (env ${m.env})`;
    $("node").textContent = m.node;
    handlers.operating_point(m.operating_point);
    setUpGoalForm(m);
    redraw();
  },
  state(m) {
    view.state = m;
    if (m.episode !== view.episode) {
      view.episode = m.episode;
      view.trail = [];
    }
    const t = view.hello.scene.trail;
    if (t) {
      const p = [m.state[t.x], m.state[t.y]];
      const last = view.trail[view.trail.length - 1];
      if (!last || last[0] !== p[0] || last[1] !== p[1]) view.trail.push(p);
      if (view.trail.length > 4000) view.trail.shift();
    }
    $("step").textContent = `step ${m.step}${m.done ? ", episode over" : ""}`;
    redraw();
  },
  requested(m) {
    log(`requested ${goalText(m.goal)} as ${m.goal.request_id}`);
  },
  suggestion(m) {
    addDecision(m);
    // After an accepted alternative the filter answers again (APPROVED): keep both goals.
    const same = view.suggestion && view.suggestion.request_id === m.request_id;
    if (!(same && m.status === "APPROVED" && view.proposed)) {
      view.requested = m.requested;
      view.proposed = m.status === "ALTERNATIVE" ? m.proposed : null;
    }
    showSuggestion(m);
    log(`${m.request_id}: ${m.status}`);
    redraw();
  },
  response(m) {
    view.answered[m.request_id] = m;
    if (view.suggestion && view.suggestion.request_id === m.request_id) {
      showSuggestion(view.suggestion);
    }
    log(`${m.request_id}: ${m.accept ? "accept" : "reject"} -> ${m.ok ? "ok" : "refused"}`);
  },
  outcome(m) {
    addOutcome(m);
    log(`${m.request_id}: outcome ${m.outcome}`);
  },
  active_goal(m) {
    view.active = m.goal;
    redraw();
  },
  monitor(m) {
    view.monitor = m;
    $("monitor").textContent =
      `monitor: V = ${fmt(m.value)} for the running goal ${m.request_id} ` +
      `(${m.safe ? "safe" : "flagged"}, threshold ${fmt(m.threshold, 3)})`;
  },
  diagnostics(m) {
    showDiagnostics(m);
  },
  operating_point(m) {
    // The monitor's, from its diagnostics (the server tells when it changes).
    $("op").textContent = `operating point: ${m.text}`;
  },
  value_map(m) {
    view.valueMap = m;
    redraw();
  },
  error(m) {
    log(`error: ${m.message}`);
  },
};

function send(obj) {
  if (socket && socket.ready) socket.send(JSON.stringify(obj));
  else log("not connected: nothing sent");
}

function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  // the page's token (served beyond loopback, the page is opened with ?token=...) goes along
  const token = new URLSearchParams(location.search).get("token");
  const query = token ? `?token=${encodeURIComponent(token)}` : "";
  const ws = new WebSocket(`${proto}//${location.host}/ws${query}`);
  socket = ws;
  $("conn").dataset.state = "connecting";
  $("conn").textContent = "connecting\u2026";
  ws.onopen = () => {
    ws.ready = true;
    $("conn").dataset.state = "open";
    $("conn").textContent = "connected";
    updateButtons();
  };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    const h = handlers[m.type];
    if (h && (view.hello || m.type === "hello")) h(m);
  };
  ws.onclose = () => {
    ws.ready = false;
    $("conn").dataset.state = "closed";
    $("conn").textContent = "disconnected: retrying";
    updateButtons();
    setTimeout(connect, 1000);
  };
}

window.addEventListener("DOMContentLoaded", () => {
  $("scene").addEventListener("click", onSceneClick);
  $("scene").addEventListener("mousemove", onSceneMove);
  $("accept").addEventListener("click", () => answer(true));
  $("reject").addEventListener("click", () => answer(false));
  $("request-object").addEventListener("click", () => {
    if (view.selectedObject) requestGoal({ object_id: view.selectedObject });
  });
  window.addEventListener("resize", redraw);
  connect();
});

// For tests and the curious: the drawing's world-to-pixel map and state.
window.saltView = {
  view,
  colors: COLORS,
  worldToCss(x, y) {
    return sceneFrame($("scene")).toPx(x, y);
  },
};
