// crane-shaper dashboard: the page's code. Everything it shows comes from the server
// (host.dashboard.server); nothing here computes a number beyond unit conversion.
"use strict";

const TOKEN = new URLSearchParams(window.location.search).get("token");
const WINDOW_S = 10.0;           // seconds of live data on the plot
const STATE_COLOURS = ["#9e9e9e", "#2e7d32", "#ef6c00"];
const dash = { displayEvery: 1, samplesReceived: 0, state: null, table: null, crane: null, design: null, mayWrite: false,
               readOnly: true, lastJob: null, tickUs: 5000, axes: 1, states: [] };
window.dashboard = dash;

function $(id) { return document.getElementById(id); }
function fmt(x, digits) { return (x === null || x === undefined) ? "-" : Number(x).toFixed(digits); }

async function api(path, body) {
  const opts = body === undefined ? {} : {
    method: "POST", body: typeof body === "string" ? body : JSON.stringify(body),
    headers: { "Content-Type": typeof body === "string" ? "text/plain" : "application/json" } };
  if (TOKEN) { opts.headers = Object.assign(opts.headers || {}, { "X-Dashboard-Token": TOKEN }); }
  const r = await fetch(path, opts);
  const data = await r.json().catch(() => ({}));
  if (!r.ok) { throw new Error(data.detail || ("HTTP " + r.status)); }
  return data;
}

// ---- the live plot ------------------------------------------------------------------------

function initLive(axes) {
  const traces = [];
  for (let a = 0; a < axes; a++) {
    traces.push({ x: [], y: [], name: "joystick " + a, mode: "lines", line: { width: 1.5, dash: "dot" } });
    traces.push({ x: [], y: [], name: "shaped " + a, mode: "lines", line: { width: 2 } });
  }
  // the net state of axis 0 as a band: one thick line per state, broken where another state holds
  dash.states.forEach((name, k) => traces.push({ x: [], y: [], name: name, mode: "lines", yaxis: "y2",
    showlegend: false, hoverinfo: "x+name", connectgaps: false,
    line: { width: 12, color: STATE_COLOURS[k] || "#000" } }));
  Plotly.newPlot("live", traces, {
    margin: { l: 50, r: 10, t: 10, b: 35 }, xaxis: { title: "t (s, board tick)" },
    yaxis: { title: "fraction of full speed", domain: [0.16, 1], range: [-1.05, 1.05] },
    yaxis2: { domain: [0, 0.08], showticklabels: false, range: [-1, 1], fixedrange: true },
    legend: { orientation: "h", y: 1.08 } }, { displayModeBar: false, responsive: true });
}

// Samples wait here and are drawn at most every DRAW_MS: the plot is redrawn a few times a second,
// never once per websocket message.
const DRAW_MS = 250;
let pending = [], drawScheduled = false;

function addSamples(samples) {
  if (!samples.length) { return; }
  pending = pending.concat(samples);
  dash.samplesReceived += samples.length;
  $("samples-count").textContent = dash.samplesReceived;
  if (!drawScheduled) { drawScheduled = true; setTimeout(draw, DRAW_MS); }
}

function draw() {
  drawScheduled = false;
  const samples = pending;
  pending = [];
  if (!samples.length) { return; }
  const axes = dash.axes, nStates = dash.states.length, n = 2 * axes + nStates;
  const xs = [], ys = [];
  for (let i = 0; i < n; i++) { xs.push([]); ys.push([]); }
  for (const [, tick, inputs, outputs, states] of samples) {
    const t = tick * dash.tickUs / 1e6;
    for (let a = 0; a < axes; a++) {
      xs[2 * a].push(t); ys[2 * a].push(inputs[a] / 32767);
      xs[2 * a + 1].push(t); ys[2 * a + 1].push(outputs[a] / 32767);
    }
    for (let k = 0; k < nStates; k++) { xs[2 * axes + k].push(t); ys[2 * axes + k].push(states[0] === k ? 0 : null); }
  }
  const keep = Math.ceil(WINDOW_S * 1e6 / dash.tickUs / dash.displayEvery);
  Plotly.extendTraces("live", { x: xs, y: ys }, [...Array(n).keys()], keep);
}

// ---- state, counters, link ----------------------------------------------------------------------

function showState(s) {
  dash.state = s;
  $("port").textContent = s.port;
  const link = $("link");
  if (s.link_ok && s.status) {
    const age = s.telemetry_age_s;
    link.textContent = "board answering" + (age !== null && age < 1 ? ", telemetry live" : ", no telemetry");
    link.className = "tag ok";
  } else {
    link.textContent = "board not answering: " + (s.link_error || "no STATUS yet");
    link.className = "tag bad";
  }
  const st = s.status;
  if (st) {
    $("st-state").textContent = dash.states[st.state] || st.state;
    $("st-tick").textContent = st.tick;
    $("st-rope").textContent = st.rope_fault ? "fault (" + st.rope_mm + " mm)" : st.rope_mm + " mm";
    $("st-segment").textContent = "table " + st.table_index;
    $("st-seq").textContent = st.active_sequence + " (slot " + st.active_slot + (st.pending ? ", new one pending" : "") + ")";
    $("st-error").textContent = st.last_error;
    $("radio-gaps").textContent = st.radio_seq_gaps;
    $("radio-drops").textContent = st.radio_dropped;
    $("radio-foreign").textContent = st.radio_foreign;
    $("radio-stale").textContent = st.radio_stale;
    $("radio-losses").textContent = st.link_losses;
  }
  $("radio-rssi").textContent = s.radio ? s.radio.rssi_dbm + " dBm (emulated link)" : "not reported by the board";
  $("st-pair").textContent = s.pair ? (s.pair.paired ? s.pair.addr64 + (s.pair.teach ? " (teach-in)" : "") : "unpaired") : "-";
  if (s.counters) {
    const rows = s.counters.map(c => '<tr title="' + c.doc.replace(/"/g, "&quot;") + '"><th>' + c.name +
      '</th><td id="counter-' + c.name + '">' + (c.value === null ? "not in STATUS" : c.value) + "</td></tr>");
    $("counters").innerHTML = rows.join("") +
      '<tr><th>malformed telemetry frames (host)</th><td id="counter-malformed_async">' + s.malformed_async + "</td></tr>";
  }
  if (s.recording) { $("rec-result").textContent = "recording " + s.recording.rows + " rows to " + s.recording.path; }
  if (dash.seenTableChange !== undefined && s.table_changed !== dash.seenTableChange) { loadTable(); }
  dash.seenTableChange = s.table_changed;
}

// ---- the table in force ------------------------------------------------------------------------

function tableRows(view) {
  if (!view) { return ""; }
  const rows = [["sequence", view.sequence], ["tables", view.num_tables]];
  view.tables.forEach((t, i) => {
    rows.push(["table " + i + " taps", t.num_taps]);
    rows.push(["table " + i + " duration", fmt(t.duration_s, 3) + " s"]);
    rows.push(["table " + i + " delays", t.delays_ticks.join(" ") + " ticks"]);
    rows.push(["table " + i + " gains", t.gains.map(g => g.toFixed(3)).join(" ")]);
  });
  rows.push(["qualify", view.qualify_ticks + " ticks (" + fmt(view.qualify_s, 3) + " s)"]);
  rows.push(["dead time", view.dead_time_ticks + " ticks (" + fmt(view.dead_time_s, 3) + " s)"]);
  rows.push(["link timeout", fmt(view.link_timeout_s, 3) + " s"]);
  rows.push(["deadband", fmt(view.deadband, 4)]);
  rows.push(["flags", view.flags.length ? view.flags.join(", ") : "none"]);
  if (view.breakpoints_mm.length) { rows.push(["rope breakpoints", view.breakpoints_mm.join(", ") + " mm"]); }
  return rows.map(([k, v]) => "<tr><th>" + k + '</th><td data-key="' + k + '">' + v + "</td></tr>").join("");
}

function plotSensitivity(current, extra) {
  const traces = current.v.map((v, i) => ({ x: current.freq_hz, y: v, name: "in force" + (current.v.length > 1 ? " " + i : ""),
                                           mode: "lines" }));
  if (extra) {
    extra.v.forEach((v, i) => traces.push({ x: extra.freq_hz, y: v, name: "new" + (extra.v.length > 1 ? " " + i : ""),
                                             mode: "lines", line: { dash: "dash" } }));
  }
  const bands = (dash.crane ? dash.crane.bands_hz : []).map(([lo, hi]) => ({
    type: "rect", xref: "x", yref: "paper", x0: lo, x1: hi, y0: 0, y1: 1, fillcolor: "#1f77b4", opacity: 0.12, line: { width: 0 } }));
  Plotly.react("sens", traces, { margin: { l: 50, r: 10, t: 10, b: 35 }, shapes: bands,
    xaxis: { title: "frequency (Hz)" }, yaxis: { title: "V (residual / unshaped)", range: [0, 1.05] },
    legend: { orientation: "h", y: 1.12 } }, { displayModeBar: false, responsive: true });
}

async function loadTable() {
  const t = await api("/api/table");
  dash.table = t;
  $("table-fields").innerHTML = tableRows(t.view);
  $("cmp-current").innerHTML = tableRows(t.view);
  plotSensitivity(t, dash.design ? dash.design.new : null);
}

async function loadCrane(file) {
  const text = await file.text();
  try {
    dash.crane = await api("/api/crane?name=" + encodeURIComponent(file.name), text);
    $("crane-name").textContent = dash.crane.name + ": modes " + dash.crane.modes_hz.map(f => f.toFixed(2)).join(", ") +
      " Hz; bands " + dash.crane.bands_hz.map(([a, b]) => a.toFixed(2) + "-" + b.toFixed(2)).join(", ") + " Hz";
    await loadTable();
  } catch (e) { $("crane-name").textContent = e.message; }
}

async function predict() {
  $("residual-pct").textContent = "computing";
  try {
    const r = await api("/api/residual", { speed_fraction: parseFloat($("res-speed").value),
                                           cruise_s: parseFloat($("res-cruise").value) });
    $("residual-pct").textContent = fmt(r.residual_pct, 2) + " %";
    $("residual-detail").textContent = "residual swing " + r.residual_deg.map(x => x.toFixed(2)).join(" / ") +
      " deg (unshaped " + r.unshaped_residual_deg.map(x => x.toFixed(2)).join(" / ") + " deg) after a " +
      fmt(r.move_s, 2) + " s move of " + fmt(r.travel_m, 2) + " m (HIL crane model)";
  } catch (e) { $("residual-pct").textContent = e.message; }
}

// ---- jobs: design, flash, pair, record -----------------------------------------------------------

async function followJob(id) {
  for (;;) {
    const j = await api("/api/job/" + id);
    $("job-log").textContent = j.log.join("\n") + (j.error ? "\nerror: " + j.error : "");
    $("job-log").scrollTop = 1e9;
    if (j.state === "done" || j.state === "failed") { dash.lastJob = j; return j; }
    await new Promise(r => setTimeout(r, 250));
  }
}

async function dryRun() {
  $("d-flash").disabled = true;
  try {
    const { job } = await api("/api/design", { vtol: parseFloat($("d-vtol").value), qualify_ms: $("d-qualify").value });
    const j = await followJob(job);
    if (j.state === "done") {
      dash.design = j.result;
      $("cmp-new").innerHTML = tableRows(j.result.new.view);
      $("d-flash").disabled = !dash.mayWrite;
      plotSensitivity(dash.table, j.result.new);
    }
  } catch (e) { $("job-log").textContent = "refused: " + e.message; }
}

async function flash() {
  try {
    const { job } = await api("/api/flash", { design: dash.design ? dash.design.design : 0 });
    const j = await followJob(job);
    $("flash-result").textContent = j.state === "done" ? "the board answers: sequence " + j.result.sequence + " active" : "failed: " + j.error;
    await loadTable();
  } catch (e) { $("flash-result").textContent = "refused: " + e.message; }
}

async function pair(body) {
  try {
    const { job } = await api("/api/pair", body);
    const j = await followJob(job);
    $("pair-result").textContent = j.state === "done" ? j.result.pairing : "failed: " + j.error;
  } catch (e) { $("pair-result").textContent = "refused: " + e.message; }
}

async function record(action) {
  try {
    const r = await api("/api/record", { action: action, path: $("rec-path").value });
    $("rec-result").textContent = action === "start" ? "recording" : "wrote " + r.rows + " rows to " + r.path;
  } catch (e) { $("rec-result").textContent = "refused: " + e.message; }
}

// ---- the websocket ---------------------------------------------------------------------------

function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  let last = null, count = 0;
  ws.onmessage = ev => {
    const m = JSON.parse(ev.data);
    addSamples(m.samples);
    count += m.samples.length;
    const now = performance.now();
    if (last === null) { last = now; } else if (now - last > 2000) {
      $("sample-rate").textContent = (count / ((now - last) / 1000)).toFixed(0) + "/s shown";
      last = now; count = 0;
    }
    if (m.state) { showState(m.state); }
  };
  ws.onclose = () => { $("link").textContent = "dashboard server gone: reconnecting"; $("link").className = "tag bad";
                       setTimeout(connect, 1000); };
}

async function start() {
  const s = await api("/api/state");
  dash.tickUs = s.info.tick_us;
  dash.axes = Math.max(1, s.info.axes || 1);
  dash.states = s.states;
  dash.displayEvery = s.display_every;
  dash.mayWrite = s.may_write;
  dash.readOnly = s.read_only;
  dash.crane = s.crane;
  $("access").textContent = s.read_only ? "read-only" : (s.may_write ? "write access" : "watching (no token)");
  $("access").className = "tag" + (s.read_only ? " ro" : "");
  document.querySelectorAll("button.write").forEach(b => { b.disabled = !s.may_write; });
  $("d-flash").disabled = true;
  initLive(dash.axes);
  showState(s);
  await loadTable();
  $("crane-file").addEventListener("change", ev => { if (ev.target.files.length) { loadCrane(ev.target.files[0]); } });
  $("res-go").addEventListener("click", predict);
  $("d-dry").addEventListener("click", dryRun);
  $("d-flash").addEventListener("click", flash);
  $("p-set").addEventListener("click", () => pair({ action: "set", addr64: $("p-addr").value }));
  $("p-clear").addEventListener("click", () => pair({ action: "clear" }));
  $("p-teach-go").addEventListener("click", () => pair({ action: "teach", teach_s: parseInt($("p-teach").value, 10) }));
  $("rec-start").addEventListener("click", () => record("start"));
  $("rec-stop").addEventListener("click", () => record("stop"));
  connect();
  dash.ready = true;
}

start();
