// shaketable dashboard: the live view (websocket frames into uPlot charts) and the runs view.
// The server sends min/max-decimated frames at up to its rate; this page appends them to a
// rolling window and redraws at most once per animation frame, so a slow tab drops redraws,
// never data, and never slows the server or the loop (they do not wait for us).
"use strict";

const WINDOW_S = 10;          // seconds of live data on screen
const RATE_HZ = 30;           // frames per second asked of the server
const $ = (id) => document.getElementById(id);

// Counters the browser tests and the docs' measurements read.
window.dash = {
  framesReceived: 0, framesDrawn: 0, rowsReceived: 0, resets: 0,
  fpsReceived: 0, fpsDrawn: 0, lastStatus: null, meta: null, runsLoaded: 0,
};

// ---------------------------------------------------------------------------------------------
// tabs

for (const b of document.querySelectorAll(".tab")) {
  b.addEventListener("click", () => show(b.dataset.view));
}
function show(view) {
  for (const b of document.querySelectorAll(".tab")) b.classList.toggle("active", b.dataset.view === view);
  $("view-live").classList.toggle("hidden", view !== "live");
  $("view-runs").classList.toggle("hidden", view !== "runs");
  if (view === "runs") loadRuns();
  else resizeAll();
  history.replaceState(null, "", view === "runs" ? "#runs" : "#live");
}

// ---------------------------------------------------------------------------------------------
// live charts

const COLORS = ["#222", "#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];

// chart id -> {series: [[key, label, scale]], opts}
const CHARTS = {
  "ch-x": { wide: true, series: [["x_ref_m", "reference", 1e3], ["x_ach_m", "achieved", 1e3], ["x_hat_m", "estimate", 1e3]] },
  "ch-v": { wide: true, series: [["v_ref_m_s", "reference", 1e3], ["v_ach_m_s", "achieved", 1e3], ["v_hat_m_s", "estimate", 1e3]] },
  "ch-a": { wide: true, series: [["a_ref_m_s2", "reference", 1], ["a_ach_m_s2", "achieved", 1], ["a_hat_m_s2", "estimate", 1]] },
  "ch-u": { series: [["torque_cmd_n_m", "torque command", 1]] },
  "ch-health": { series: [["cam_age_s", "camera age (ms)", 1e3], ["enc_minus_shaft_m", "encoder − shaft (mm)", 1e3]] },
  "ch-r": { log: true, series: [["r_enc", "R encoder", 1], ["r_cam", "R camera", 1], ["r_acc", "R accel", 1]] },
  "ch-q": { log: true, series: [["q_id", "Q id", 1], ["q_iq", "Q iq", 1], ["q_w", "Q ω", 1], ["q_theta", "Q θ", 1], ["q_tload", "Q load", 1]] },
  "ch-nis": { log: true, series: [["nis_enc", "NIS encoder", 1], ["nis_cam", "NIS camera", 1], ["nis_acc", "NIS accel", 1], ["nees", "NEES (needs the truth)", 1]] },
  "ch-timing": { log: true, series: [["lateness_us", "wake lateness", 1], ["compute_us", "compute", 1]] },
};

const live = { t: [], cols: {}, charts: {}, dirty: false, lastT: null };

function chartWidth(el) {
  return Math.max(200, el.parentElement.clientWidth - 16);
}

function makeCharts() {
  for (const [id, c] of Object.entries(CHARTS)) {
    const el = $(id);
    const series = [{}];
    c.series.forEach(([k, label], i) => {
      // Camera series have a value a frame (30 Hz) and gaps between: join those points; every
      // other gap is a real one (no sample) and stays a gap.
      series.push({ label, stroke: COLORS[i % COLORS.length], width: 1, spanGaps: k.includes("cam") });
      live.cols[k] = [];
    });
    const opts = {
      width: chartWidth(el), height: c.wide ? 170 : 150,
      scales: { x: { time: false }, y: c.log ? { distr: 3 } : {} },
      axes: [{ label: "t (s)", size: 30 }, { size: 64, values: (u, splits) => {
        // A log axis gets a split per decade: label at most about five of them.
        const every = c.log ? Math.max(1, Math.ceil(splits.length / 5)) : 1;
        return splits.map((v, i) => (i % every ? "" : axisLabel(v)));
      } }],
      series, legend: { live: false },
      cursor: { drag: { x: false, y: false } },
    };
    live.charts[id] = new uPlot(opts, emptyData(c), el);
  }
  window.addEventListener("resize", resizeAll);
}
// uPlot's default tick labels round small values (R of 1e-10, accelerations of 0.01) to "0".
function axisLabel(v) {
  if (v === null || v === undefined) return "";
  const a = Math.abs(v);
  if (a === 0) return "0";
  if (a < 1e-2 || a >= 1e5) return v.toExponential(0);
  return String(+v.toPrecision(3));
}
function emptyData(c) { return [[], ...c.series.map(() => [])]; }
function resizeAll() {
  for (const [id, u] of Object.entries(live.charts)) u.setSize({ width: chartWidth($(id)), height: u.height });
}

function resetLive() {
  live.t = [];
  for (const k of Object.keys(live.cols)) live.cols[k] = [];
  live.dirty = true;
  window.dash.resets++;
}

function appendFrame(f) {
  const n = f.t.length;
  for (let i = 0; i < n; i++) live.t.push(f.t[i]);
  for (const k of Object.keys(live.cols)) {
    const src = f.series[k];
    const dst = live.cols[k];
    for (let i = 0; i < n; i++) dst.push(src ? src[i] : null);
  }
  // Keep WINDOW_S seconds (the arrays are short: 200 points per second per series).
  if (n) {
    const tEnd = live.t[live.t.length - 1];
    let cut = 0;
    while (cut < live.t.length && live.t[cut] < tEnd - WINDOW_S) cut++;
    if (cut > 0) {
      live.t.splice(0, cut);
      for (const k of Object.keys(live.cols)) live.cols[k].splice(0, cut);
    }
    live.lastT = tEnd;
  }
  live.dirty = true;
}

function draw() {
  if (live.dirty) {
    live.dirty = false;
    for (const [id, c] of Object.entries(CHARTS)) {
      const data = [live.t];
      for (const [k, , scale] of c.series) {
        const col = live.cols[k];
        if (scale === 1 && !c.log) data.push(col);
        else data.push(col.map((v) => (v === null ? null : (c.log && v <= 0 ? null : v * scale))));
      }
      live.charts[id].setData(data);
    }
    window.dash.framesDrawn++;
  }
  requestAnimationFrame(draw);
}

// ---------------------------------------------------------------------------------------------
// live panels

function fmt(v, d = 3) {
  if (v === null || v === undefined) return "-";
  if (typeof v !== "number") return String(v);
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
  return v.toFixed(d).replace(/\.?0+$/, "") || "0";
}

function showHealth(h) {
  const rows = [
    ["camera age (ms, max in frame)", h.camera_age_ms], ["no camera sample for (ms)", h.no_camera_ms],
    ["stale samples dropped", h.samples_stale], ["samples lost", h.samples_missing],
    ["linear encoder unchanged (ms)", h.encoder_same_ms], ["shaft encoder unchanged (ms)", h.shaft_same_ms],
    ["accelerometer code repeated (ms)", h.accel_same_ms],
    ["encoder disagreement (mm, max in frame)", h.encoder_disagreement_mm],
    ["R (enc, cam, acc)", h.R.map((v) => fmt(v)).join(", ")],
  ];
  $("health").innerHTML = rows.map(([k, v]) => `<tr><td>${k}</td><td><b>${fmt(v)}</b></td></tr>`).join("");
}

function showTiming(t) {
  const max = Math.max(1, ...t.hist);
  $("hist").innerHTML = t.hist.map((c, i) => {
    const h = c ? Math.max(2, Math.round(50 * Math.log10(1 + c) / Math.log10(1 + max))) : 0;
    const late = i >= 4 ? " late" : "";
    return `<div class="b${late}" title="${c} cycles"><span>${c}</span><i style="height:${h}px"></i><span>${t.hist_labels[i]}</span></div>`;
  }).join("");
  $("missed").textContent = fmt(t.missed_deadlines);
  $("missed-row").textContent = fmt(t.missed_row);
  $("lat-max").textContent = fmt(t.lateness_max_us, 1);
  $("comp-max").textContent = fmt(t.compute_max_us, 1);
}

function showInterlocks(list) {
  const tb = $("interlocks").querySelector("tbody");
  tb.innerHTML = list.map((it) => {
    const st = it.state === "n/a" ? "na" : it.state;
    const thr = it.threshold === null ? "" : `${fmt(it.threshold)} ${it.unit}`;
    const val = it.value === null ? "" : `${fmt(it.value)} ${it.unit}`;
    return `<tr class="st-${st}" data-interlock="${it.name}"><td>${it.name}</td><td>${val}</td><td>${thr}</td><td>${it.state}</td></tr>`;
  }).join("");
}

function showStatus(s) {
  window.dash.lastStatus = s;
  $("live-state").textContent = s.state;
  $("live-run").textContent = s.run || "-";
  $("live-message").textContent = s.message || "";
  const active = s.state === "running" || s.state === "starting";
  $("abort").disabled = !active;
  $("start-virtual").disabled = active || s.state === "stopping";
  $("start-sim").disabled = active || s.state === "stopping";
}

// ---------------------------------------------------------------------------------------------
// the websocket

let fpsWindow = { t0: performance.now(), r: 0, d: 0 };
setInterval(() => {
  const now = performance.now();
  const dt = (now - fpsWindow.t0) / 1000;
  window.dash.fpsReceived = (window.dash.framesReceived - fpsWindow.r) / dt;
  window.dash.fpsDrawn = (window.dash.framesDrawn - fpsWindow.d) / dt;
  $("fps-received").textContent = window.dash.fpsReceived.toFixed(1);
  $("fps-drawn").textContent = window.dash.fpsDrawn.toFixed(1);
  fpsWindow = { t0: now, r: window.dash.framesReceived, d: window.dash.framesDrawn };
}, 2000);

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws/live?rate=${RATE_HZ}`);
  ws.onopen = () => { $("conn").textContent = "connected"; $("conn").className = "pill ok"; };
  ws.onclose = () => {
    $("conn").textContent = "disconnected"; $("conn").className = "pill bad";
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "reset") { resetLive(); showStatus(m.status); }
    else if (m.type === "meta") {
      window.dash.meta = m.meta;
      // A replay has no control loop: its "lateness" is the playback's own pacing.
      $("timing-title").textContent = m.meta.source === "replay"
        ? "Replay pacing (µs): a playback, not a control loop" : "Loop timing (µs)";
    }
    else if (m.type === "status") { showStatus(m.status); }
    else if (m.type === "frame") {
      window.dash.framesReceived++;
      window.dash.rowsReceived += m.rows;
      $("frames-received").textContent = window.dash.framesReceived;
      $("rows-received").textContent = window.dash.rowsReceived;
      appendFrame(m);
      if (live.lastT !== null) $("live-t").textContent = live.lastT.toFixed(2);
      $("live-phase").textContent = m.phase || "-";
      showHealth(m.health);
      showTiming(m.timing);
      showInterlocks(m.interlocks);
      showStatus(m.status);
      ws.send("ack");  // the server sends at most a few frames ahead of our acks
    }
  };
}

async function post(url, body) {
  const r = await fetch(url, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body || {}) });
  const j = await r.json();
  if (!r.ok) $("live-message").textContent = `error: ${j.error}`;
  else showStatus(j);
  return j;
}

$("abort").addEventListener("click", async () => {
  // The confirmation is the point: a stray click must not stop a test.
  if (!window.confirm("Abort the run? The table ramps down to rest and the drive is disabled.")) return;
  await post("/api/live/abort");
});
$("start-virtual").addEventListener("click", () => post("/api/live/start", { source: "virtual" }));
$("start-sim").addEventListener("click", () => post("/api/live/start", { source: "sim" }));

// ---------------------------------------------------------------------------------------------
// runs view

const RUN_COLUMNS = [
  ["id", "run"], ["motion", "motion"], ["controller", "controller"], ["estimator", "estimator"],
  ["rmse_displacement_mm", "RMSE x (mm)"], ["rmse_velocity_mm_s", "RMSE v (mm/s)"],
  ["rmse_acceleration_m_s2", "RMSE a (m/s²)"], ["peak_error_displacement_mm", "peak err x (mm)"],
  ["command_rms", "command RMS"], ["timing.p99_lateness_us", "p99 lateness (µs)"],
  ["timing.missed_deadlines", "missed"], ["steps", "steps"], ["partial", "partial"],
  ["safety_stop", "safety stop"],
];
const runsState = { runs: [], sortKey: null, sortDir: 1 };

function cell(run, key) {
  if (key === "id") return run.id;
  if (key === "partial") return run.partial;
  return run.metrics[key];
}

async function loadRuns() {
  const r = await fetch("/api/runs");
  const j = await r.json();
  runsState.runs = j.runs;
  $("runs-root").textContent = j.root;
  $("runs-count").textContent = j.runs.length;
  $("reports").innerHTML = j.reports.map((rep) => `<li>${rep.id}: ` + rep.files.map(
    (f) => `<a href="/files/${encodeURI(rep.id)}/${f}" target="_blank">${f}</a>`).join(" ") + "</li>").join("") || "<li>none</li>";
  renderRuns();
  window.dash.runsLoaded++;
}

function sortRuns() {
  const k = runsState.sortKey;
  if (!k) return runsState.runs;
  return [...runsState.runs].sort((a, b) => {
    const x = cell(a, k), y = cell(b, k);
    if (x === y) return 0;
    if (x === null || x === undefined) return 1;     // blanks last, both ways
    if (y === null || y === undefined) return -1;
    if (typeof x === "number" && typeof y === "number") return runsState.sortDir * (x - y);
    return runsState.sortDir * String(x).localeCompare(String(y));
  });
}

function renderRuns() {
  const head = $("runs").querySelector("thead");
  head.innerHTML = "<tr><th data-key=''>✓</th>" + RUN_COLUMNS.map(([k, label]) => {
    const cls = runsState.sortKey === k ? (runsState.sortDir > 0 ? "sorted-asc" : "sorted-desc") : "";
    return `<th data-key="${k}" class="${cls}">${label}</th>`;
  }).join("") + "</tr>";
  for (const th of head.querySelectorAll("th[data-key]")) {
    if (!th.dataset.key) continue;
    th.addEventListener("click", () => {
      const k = th.dataset.key;
      runsState.sortDir = runsState.sortKey === k ? -runsState.sortDir : 1;
      runsState.sortKey = k;
      renderRuns();
    });
  }
  const tb = $("runs").querySelector("tbody");
  tb.innerHTML = sortRuns().map((run) => {
    const tds = RUN_COLUMNS.map(([k]) => {
      const v = cell(run, k);
      const num = typeof v === "number";
      const text = k === "id" ? `<a href="#" data-open="${run.id}">${run.id}</a>` : (num ? fmt(v) : (v === null || v === undefined ? "" : String(v)));
      return `<td class="${num ? "num" : ""}" data-key="${k}" data-value="${v === null || v === undefined ? "" : v}">${text}</td>`;
    }).join("");
    return `<tr class="${run.partial ? "partial" : ""}" data-run="${run.id}"><td><input type="checkbox" data-select="${run.id}" ${run.signals ? "" : "disabled"}></td>${tds}</tr>`;
  }).join("");
  for (const a of tb.querySelectorAll("a[data-open]")) {
    a.addEventListener("click", (ev) => { ev.preventDefault(); openRun(a.dataset.open); });
  }
}

function openRun(id) {
  const run = runsState.runs.find((r) => r.id === id);
  const box = $("run-detail");
  box.classList.remove("hidden");
  const figs = run.figures.map((f) => `<div><div>${f}</div><img src="/files/${encodeURI(id)}/${f}" alt="${f}"></div>`).join("");
  const m = Object.entries(run.metrics).map(([k, v]) => `<tr><td>${k}</td><td>${fmt(v, 4)}</td></tr>`).join("");
  box.innerHTML = `<h2>${id}${run.partial ? " (partial)" : ""}</h2>` +
    (run.safety_stop ? `<p class="message">safety stop: ${run.safety_stop}</p>` : "") +
    `<p><a href="/files/${encodeURI(id)}/metrics.json" target="_blank">metrics.json</a> · <a href="/files/${encodeURI(id)}/config.toml" target="_blank">config.toml</a></p>` +
    `<div class="figs">${figs || "no figures"}</div><table class="kv">${m}</table>`;
  box.scrollIntoView();
}

let overlayChart = null;
async function overlay() {
  const ids = [...document.querySelectorAll("input[data-select]:checked")].map((c) => c.dataset.select);
  if (ids.length < 2) { alert("Select two or more runs to overlay."); return; }
  const sig = $("overlay-signal").value;
  const got = await Promise.all(ids.map((id) => fetch(`/api/runs/signals?run=${encodeURIComponent(id)}&names=${sig}&points=3000`).then((r) => r.json())));
  const tables = got.filter((g) => g[sig]).map((g) => [g.t, g[sig]]);
  const data = uPlot.join(tables);
  const series = [{}, ...got.filter((g) => g[sig]).map((g, i) => ({ label: g.run, stroke: COLORS[i % COLORS.length], width: 1, spanGaps: true }))];
  $("overlay-box").classList.remove("hidden");
  $("overlay-title").textContent = `Overlay: ${sig} (min/max decimated on the server)`;
  const el = $("ch-overlay");
  if (overlayChart) overlayChart.destroy();
  overlayChart = new uPlot({ width: chartWidth(el), height: 260, scales: { x: { time: false } }, axes: [{ label: "t (s)" }, {}], series }, data, el);
  window.dash.overlaySeries = series.length - 1;
}
$("overlay").addEventListener("click", overlay);
$("refresh-runs").addEventListener("click", loadRuns);

// ---------------------------------------------------------------------------------------------

makeCharts();
requestAnimationFrame(draw);
connect();
show(location.hash === "#runs" ? "runs" : "live");
