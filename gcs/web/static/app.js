// Swarmlink web view: the connection and the page's state. The server sends `hello`, then `frame`s at
// its frame rate, `history` (plot window and trails) and `topology` when it changes. Everything the
// page shows is kept in SL.state, which tests read through the DevTools protocol.
"use strict";

const SL = {
  token: new URLSearchParams(location.search).get("token"),
  state: {
    connected: false, hello: null, frame: null, frames: 0, fps: 0, topology: null,
    tracks: {},          // id -> {t: [], form: [], obs: [], p: []}: the plot window and the trails
    leaderTrail: [],     // [[t, x, y, z]]
    updates: {},         // id -> how many new samples of that agent the page has drawn
    drawn: null,         // what the last render put on the canvases (see draw.js)
    graph: null,         // what the graph shows (see graph.js)
    lastReply: null, lastCommand: null,
  },
  colors: ["#2563eb", "#d97706", "#059669", "#db2777", "#7c3aed", "#0891b2", "#65a30d", "#dc2626"],
  arrivals: [],
};

SL.color = function (id) { return SL.colors[(id - 1) % SL.colors.length]; };

SL.start = function () {
  SL.controls.init();
  SL.connect();
};

SL.connect = function () {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  const q = SL.token ? "?token=" + encodeURIComponent(SL.token) : "";
  const ws = new WebSocket(proto + "//" + location.host + "/ws" + q);
  SL.ws = ws;
  ws.onopen = function () { SL.state.connected = true; SL.badge("conn", "online", "ok"); };
  ws.onclose = function () {
    SL.state.connected = false;
    SL.badge("conn", "offline", "bad");
    setTimeout(SL.connect, 1000);
  };
  ws.onmessage = function (ev) { SL.receive(JSON.parse(ev.data)); };
};

SL.send = function (msg) {
  if (SL.ws && SL.ws.readyState === WebSocket.OPEN) SL.ws.send(JSON.stringify(msg));
};

SL.receive = function (msg) {
  if (msg.type === "hello") SL.onHello(msg);
  else if (msg.type === "frame") SL.onFrame(msg);
  else if (msg.type === "history") SL.onHistory(msg);
  else if (msg.type === "topology") SL.onTopology(msg);
};

SL.onHello = function (h) {
  const st = SL.state;
  st.hello = h;
  st.tracks = {};
  st.leaderTrail = [];
  h.agents.forEach(function (a) { st.tracks[a.id] = SL.emptyTrack(); st.updates[a.id] = st.updates[a.id] || 0; });
  document.getElementById("name").textContent = h.name + (h.run ? " — " + h.run : "");
  SL.badge("mode", h.mode === "live" ? "LIVE" : "REPLAY", h.mode === "live" ? "ok" : "warn");
  document.getElementById("criterion").textContent = h.threshold_m;
  document.getElementById("readonly").hidden = h.editable;
  SL.controls.onHello(h);
  SL.draw.onHello(h);
};

SL.emptyTrack = function () { return {t: [], form: [], obs: [], p: []}; };

SL.onHistory = function (msg) {
  const st = SL.state;
  Object.keys(st.tracks).forEach(function (id) { st.tracks[id] = SL.emptyTrack(); });
  st.leaderTrail = [];
  Object.keys(msg.agents).forEach(function (id) {
    const a = msg.agents[id];
    st.tracks[id] = {t: a.t.slice(), form: a.form.slice(), obs: a.obs.slice(), p: a.p.slice()};
  });
  st.historyAt = st.frame ? st.frame.t : null;
};

SL.onFrame = function (f) {
  const st = SL.state, h = st.hello;
  if (!h) return;
  if (st.frame && f.t < st.frame.t - 1e-6) {  // the clock went back (a replay seek): start the trails over
    st.leaderTrail = [];
  }
  const now = performance.now();
  SL.arrivals.push(now);
  while (SL.arrivals.length && now - SL.arrivals[0] > 2000) SL.arrivals.shift();
  st.fps = SL.arrivals.length > 1 ? 1000 * (SL.arrivals.length - 1) / (now - SL.arrivals[0]) : 0;
  f.agents.forEach(function (a) {
    const tr = st.tracks[a.id] || (st.tracks[a.id] = SL.emptyTrack());
    const last = tr.t.length ? tr.t[tr.t.length - 1] : -Infinity;
    if (a.t < last - 1e-6) { st.tracks[a.id] = SL.emptyTrack(); }
    const track = st.tracks[a.id];
    if (!track.t.length || a.t > track.t[track.t.length - 1]) {
      track.t.push(a.t); track.form.push(a.form); track.obs.push(a.obs); track.p.push(a.p);
      st.updates[a.id] = (st.updates[a.id] || 0) + 1;
    }
    SL.trim(track, f.t - h.plot_s);
  });
  if (f.leader) {
    st.leaderTrail.push([f.t].concat(f.leader));
    while (st.leaderTrail.length && st.leaderTrail[0][0] < f.t - h.trail_s) st.leaderTrail.shift();
  }
  st.frame = f;
  st.frames += 1;
  SL.render();
};

SL.trim = function (tr, t_min) {
  let k = 0;
  while (k < tr.t.length && tr.t[k] < t_min) k++;
  if (k) { tr.t.splice(0, k); tr.form.splice(0, k); tr.obs.splice(0, k); tr.p.splice(0, k); }
};

SL.onTopology = function (msg) {
  SL.state.topology = msg;
  SL.graph.render(msg);
  SL.controls.onTopology(msg);
};

SL.render = function () {
  const st = SL.state, f = st.frame;
  SL.text("clock", f.flight_t === null ? "before the synchronised start" : "t = " + f.flight_t.toFixed(1) + " s");
  SL.text("rate", st.fps.toFixed(0) + " fps");
  SL.draw.render(st);
  SL.controls.onFrame(f);
};

SL.text = function (id, text) {  // only a change costs the browser a repaint
  const el = document.getElementById(id);
  if (el.textContent !== text) el.textContent = text;
};

SL.badge = function (id, text, kind) {
  const el = document.getElementById(id);
  el.textContent = text;
  el.className = "badge" + (kind ? " " + kind : "");
};

// POST JSON to the server (with the token, if the page was opened with one).
SL.post = async function (path, body) {
  const headers = {"Content-Type": "application/json"};
  if (SL.token) headers["X-Swarmlink-Token"] = SL.token;
  try {
    const r = await fetch(path, {method: "POST", headers: headers, body: JSON.stringify(body)});
    const d = await r.json();
    d.status = r.status;
    return d;
  } catch (e) {
    return {ok: false, error: "no answer from the web view: " + e, status: 0};
  }
};
