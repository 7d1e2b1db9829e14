// Swarmlink web view: the agents table, the graph edits, Land all / Hold all and the replay bar.
// Edits go to the server, which submits them through the same propose/validate path as `gcs topology`.
"use strict";

SL.controls = {confirming: null, dragging: false, lastSeek: 0};

SL.controls.init = function () {
  const c = SL.controls, $ = function (id) { return document.getElementById(id); };
  $("leader-move").onclick = function () { c.edit({edit: {leader: [Number($("leader-to").value)]}}); };
  $("cut").onclick = function () { c.edit({edit: {cut: [[Number($("cut-i").value), Number($("cut-j").value)]]}}); };
  $("link").onclick = function () {
    c.edit({edit: {link: [[Number($("link-i").value), Number($("link-j").value), Number($("link-w").value)]]}});
  };
  $("apply").onclick = function () { c.edit({text: $("topo-text").value}); };
  ["hold-all", "land-all"].forEach(function (id) { $(id).onclick = function () { c.command($(id)); }; });
  $("play").onclick = function () { SL.send({type: "play", on: !(SL.state.frame && SL.state.frame.playing)}); };
  $("speed").onchange = function () { SL.send({type: "speed", x: Number($("speed").value)}); };
  const slider = $("slider");
  slider.addEventListener("pointerdown", function () { c.dragging = true; });
  slider.addEventListener("pointerup", function () { c.dragging = false; });
  slider.addEventListener("input", function () {
    const now = performance.now();
    if (now - c.lastSeek > 100) { c.lastSeek = now; SL.send({type: "seek", t: Number(slider.value)}); }
  });
  slider.addEventListener("change", function () { SL.send({type: "seek", t: Number(slider.value)}); });
};

SL.controls.onHello = function (h) {
  const $ = function (id) { return document.getElementById(id); };
  ["leader-to", "cut-i", "cut-j", "link-i", "link-j"].forEach(function (id, k) {
    const sel = $(id);
    sel.innerHTML = "";
    h.agents.forEach(function (a) { const o = document.createElement("option"); o.value = a.id; o.textContent = a.id; sel.appendChild(o); });
    if (k === 2 || k === 4) sel.selectedIndex = Math.min(1, h.agents.length - 1);
  });
  const live = h.mode === "live";
  document.querySelectorAll("button.edit, button.cmd, #topo-text, #force").forEach(function (el) {
    el.disabled = !(live && h.editable);
  });
  $("edit-panel").style.opacity = live ? 1 : 0.55;
  $("replay-bar").hidden = live;
  if (!live) { $("slider").min = h.t_range[0]; $("slider").max = h.t_range[1]; }
  SL.controls.table(h);
};

SL.controls.table = function (h) {
  const body = document.querySelector("#agents tbody");
  body.innerHTML = "";
  h.agents.forEach(function (a) {
    const tr = document.createElement("tr");
    tr.dataset.agent = a.id;
    tr.innerHTML = '<td><span class="swatch" style="background:' + SL.color(a.id) + '"></span>' + a.id + "</td>" +
      '<td class="phase">–</td><td class="mode"><span class="badge">–</span></td><td class="armed">–</td>' +
      '<td class="num hz">–</td><td class="runs">–</td><td class="ack">–</td><td class="num form">–</td><td class="num obs">–</td>' +
      '<td class="num pos">–</td>';
    body.appendChild(tr);
  });
};

// Table cells are rewritten only when their content changes: the page stays cheap to draw.
SL.controls.cell = function (row, cls, html, color) {
  const el = row.querySelector("." + cls);
  if (el.dataset.html !== html) { el.innerHTML = html; el.dataset.html = html; }
  if (color !== undefined && el.style.color !== color) el.style.color = color;
};

SL.controls.TABLE_EVERY = 3;  // the table is text to read: a third of the frame rate is plenty

SL.controls.onFrame = function (f) {
  const h = SL.state.hello, thr = h.threshold_m, topo = SL.state.topology, cell = SL.controls.cell;
  if (SL.state.frames % SL.controls.TABLE_EVERY === 0) f.agents.forEach(function (a) {
    const row = document.querySelector('#agents tr[data-agent="' + a.id + '"]');
    if (!row) return;
    const modeKind = a.mode === "OFFBOARD" ? "ok" : (a.mode === "HOLD" || a.mode === "LAND" ? "warn" : "");
    const hzKind = a.hz >= 95 ? "ok" : (a.hz >= 80 ? "warn" : "bad");
    cell(row, "phase", a.phase + (a.stale.length ? " (stale " + a.stale.join(",") + ")" : ""));
    cell(row, "mode", '<span class="badge ' + modeKind + '">' + a.mode + "</span>");
    cell(row, "armed", a.armed ? '<span class="badge ok">armed</span>' : '<span class="badge">disarmed</span>');
    cell(row, "hz", '<span class="badge ' + hzKind + '">' + a.hz.toFixed(0) + " Hz</span>");
    cell(row, "runs", "v" + a.topo);
    cell(row, "form", (100 * a.form).toFixed(1) + " cm", a.form < thr ? "rgb(21, 128, 61)" : "rgb(185, 28, 28)");
    cell(row, "obs", (100 * a.obs).toFixed(1) + " cm");
    cell(row, "ack", SL.controls.ackText(topo, a.id));
    cell(row, "pos", a.p.map(function (x) { return x.toFixed(1); }).join(", "));
  });
  if (h.mode === "replay") {
    const s = document.getElementById("slider");
    if (!SL.controls.dragging) s.value = f.t;
    document.getElementById("replay-time").textContent = f.t.toFixed(1) + " / " + h.t_range[1].toFixed(1) + " s";
    document.getElementById("play").textContent = f.playing ? "Pause" : "Play";
  }
};

SL.controls.ackText = function (topo, id) {
  if (!topo || !topo.reachable) return "–";
  const runs = topo.applied[String(id)], lat = topo.latency_ms[String(id)];
  if (runs === topo.version) return (lat !== undefined && lat !== null) ? "v" + runs + " in " + lat.toFixed(1) + " ms" : "v" + runs;
  return "waiting for v" + topo.version;
};

SL.controls.onTopology = function (t) {
  const box = document.getElementById("acks");
  if (!t.reachable) { box.textContent = ""; return; }
  const lines = t.ids.map(function (id) { return "agent " + id + ": " + SL.controls.ackText(t, id); });
  const e = t.last_edit;
  if (e) {
    lines.unshift(e.to_all_acks_ms === null
      ? "v" + e.version + ": waiting for agents " + e.expected.join(", ")
      : "v" + e.version + ": acknowledged by every live agent, " + e.to_all_acks_ms.toFixed(1) + " ms after the request");
  }
  box.textContent = lines.join("\n");
  SL.state.acks = {version: t.version, applied: t.applied, latency_ms: t.latency_ms, last_edit: e};
};

SL.controls.edit = async function (body) {
  const out = document.getElementById("edit-result");
  body.force = document.getElementById("force").checked;
  out.textContent = "sending…";
  out.className = "note";
  const started = performance.now();
  const r = await SL.post("/api/topology", body);
  r.round_trip_ms = performance.now() - started;
  SL.state.lastReply = r;
  if (r.ok) {
    out.textContent = "published v" + r.version + (r.forced ? " BY FORCE: agents " + r.cut_off.join(", ") + " cannot reach the leader" : "") +
      "; waiting for the agents' acknowledgements";
    out.className = r.forced ? "note bad" : "note ok";
  } else {
    out.textContent = "refused: " + r.error;
    out.className = "note bad";
  }
  return r;
};

// Land all / Hold all take two clicks: the first arms the button for a few seconds.
SL.controls.command = async function (button) {
  const c = SL.controls, name = button.dataset.command, label = name === "land" ? "Land all" : "Hold all";
  if (c.confirming !== button) {
    if (c.confirming) c.disarm();
    c.confirming = button;
    button.textContent = "Confirm: " + label.toLowerCase() + "?";
    button.classList.add("armed-confirm");
    c.timer = setTimeout(c.disarm, 4000);
    return null;
  }
  c.disarm();
  const r = await SL.post("/api/command", {command: name});
  SL.state.lastCommand = r;
  const out = document.getElementById("edit-result");
  out.textContent = r.ok ? label + ": sent to every agent" : label + " refused: " + r.error;
  out.className = r.ok ? "note ok" : "note bad";
  return r;
};

SL.controls.disarm = function () {
  const c = SL.controls;
  clearTimeout(c.timer);
  if (c.confirming) {
    c.confirming.textContent = c.confirming.dataset.command === "land" ? "Land all" : "Hold all";
    c.confirming.classList.remove("armed-confirm");
  }
  c.confirming = null;
};
