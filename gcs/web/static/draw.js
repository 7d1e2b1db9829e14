// Swarmlink web view: the top view, the height strip and the per-agent error plots, on canvases.
"use strict";

SL.draw = {
  extent: 6,  // half-width of the top view (m); grows to keep everything in view, never shrinks
  center: [0, 0],
  zMax: 5,
  plots: {},
};

SL.draw.onHello = function (h) {
  const d = SL.draw;
  let r = 1;
  h.agents.forEach(function (a) { r = Math.max(r, Math.hypot(a.offset[0], a.offset[1])); });
  d.extent = r + 3;
  d.center = [0, 0];
  const box = document.getElementById("plots");
  box.innerHTML = "";
  d.plots = {};
  h.agents.forEach(function (a) {
    const c = document.createElement("canvas");
    c.width = 330; c.height = 120;
    c.dataset.agent = a.id;
    box.appendChild(c);
    d.plots[a.id] = c;
  });
};

SL.draw.render = function (st) {
  SL.draw.top(st);
  SL.draw.height(st);
  SL.draw.errors(st);
};

// World (x east, y north) to canvas pixels.
SL.draw.mapper = function (canvas) {
  const d = SL.draw, s = Math.min(canvas.width, canvas.height) / (2 * d.extent);
  return function (x, y) { return [canvas.width / 2 + (x - d.center[0]) * s, canvas.height / 2 - (y - d.center[1]) * s]; };
};

SL.draw.fit = function (points) {
  const d = SL.draw;
  points.forEach(function (p) {
    if (!p) return;
    const need = Math.max(Math.abs(p[0] - d.center[0]), Math.abs(p[1] - d.center[1])) + 1;
    if (need > d.extent && need < 1000) d.extent = need;
  });
};

SL.draw.top = function (st) {
  const c = document.getElementById("top"), g = c.getContext("2d"), f = st.frame;
  const pts = f.agents.map(function (a) { return a.p; }).concat(f.agents.map(function (a) { return a.slot; }), [f.leader]);
  SL.draw.fit(pts);
  const m = SL.draw.mapper(c), ext = SL.draw.extent;
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = "#eceef2"; g.lineWidth = 1; g.fillStyle = "#9ca3af"; g.font = "11px system-ui";
  const step = ext > 12 ? 5 : (ext > 6 ? 2 : 1);
  for (let v = -Math.ceil(ext / step) * step; v <= ext; v += step) {
    let a = m(v, -ext), b = m(v, ext);
    g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
    a = m(-ext, v); b = m(ext, v);
    g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
    const o = m(v, 0); g.fillText(String(v), o[0] + 2, c.height - 4);
  }
  const drawn = {vehicles: {}, slots: {}, leader: null, t: f.t};
  // leader trail and marker
  if (st.leaderTrail.length > 1) {
    g.strokeStyle = "rgba(185,28,28,.35)"; g.lineWidth = 2; g.beginPath();
    st.leaderTrail.forEach(function (p, k) { const q = m(p[1], p[2]); if (k) g.lineTo(q[0], q[1]); else g.moveTo(q[0], q[1]); });
    g.stroke();
  }
  f.agents.forEach(function (a) {
    const col = SL.color(a.id), tr = st.tracks[a.id];
    // trail: the last trail_s seconds of samples
    if (tr && tr.p.length > 1) {
      g.strokeStyle = col; g.globalAlpha = 0.35; g.lineWidth = 2; g.beginPath();
      let started = false;
      for (let k = 0; k < tr.p.length; k++) {
        if (tr.t[k] < f.t - st.hello.trail_s - 0.5 && st.hello.mode === "live") continue;
        if (st.hello.mode === "replay" && tr.t[k] < a.t - st.hello.trail_s) continue;
        const q = m(tr.p[k][0], tr.p[k][1]);
        if (started) g.lineTo(q[0], q[1]); else { g.moveTo(q[0], q[1]); started = true; }
      }
      g.stroke(); g.globalAlpha = 1;
    }
    const v = m(a.p[0], a.p[1]);
    if (a.slot) {
      const s = m(a.slot[0], a.slot[1]);
      g.setLineDash([3, 3]); g.strokeStyle = col; g.lineWidth = 1;
      g.beginPath(); g.moveTo(v[0], v[1]); g.lineTo(s[0], s[1]); g.stroke(); g.setLineDash([]);
      g.beginPath(); g.arc(s[0], s[1], 9, 0, 2 * Math.PI); g.lineWidth = 1.5; g.stroke();
      drawn.slots[a.id] = s;
    }
    const e = m(a.p_hat[0], a.p_hat[1]);
    g.strokeStyle = col; g.lineWidth = 1.5; g.beginPath();
    g.moveTo(e[0] - 4, e[1] - 4); g.lineTo(e[0] + 4, e[1] + 4); g.moveTo(e[0] - 4, e[1] + 4); g.lineTo(e[0] + 4, e[1] - 4); g.stroke();
    const stale = a.age !== null && a.age > 1.0;  // no status for a second: drawn faded where it was last seen
    g.globalAlpha = stale ? 0.35 : 1;
    g.fillStyle = col; g.beginPath(); g.arc(v[0], v[1], 6, 0, 2 * Math.PI); g.fill();
    g.fillStyle = "#111827"; g.font = "bold 12px system-ui";
    g.fillText(String(a.id) + (stale ? " (no status for " + a.age.toFixed(0) + " s)" : ""), v[0] + 8, v[1] - 8);
    g.globalAlpha = 1;
    drawn.vehicles[a.id] = {x: a.p[0], y: a.p[1], z: a.p[2], px: v[0], py: v[1], seq: a.seq};
  });
  if (f.leader) {
    const l = m(f.leader[0], f.leader[1]);
    g.fillStyle = "#b91c1c"; g.beginPath();
    g.moveTo(l[0], l[1] - 8); g.lineTo(l[0] + 8, l[1]); g.lineTo(l[0], l[1] + 8); g.lineTo(l[0] - 8, l[1]); g.closePath(); g.fill();
    g.font = "bold 12px system-ui"; g.fillText("leader", l[0] + 10, l[1] + 4);
    drawn.leader = {x: f.leader[0], y: f.leader[1], z: f.leader[2], px: l[0], py: l[1]};
  }
  st.drawn = drawn;
};

SL.draw.height = function (st) {
  const c = document.getElementById("height"), g = c.getContext("2d"), f = st.frame, d = SL.draw;
  f.agents.forEach(function (a) { d.zMax = Math.max(d.zMax, a.p[2] + 1, a.slot ? a.slot[2] + 1 : 0); });
  const top = 14, bottom = c.height - 18, y = function (z) { return bottom - (bottom - top) * z / d.zMax; };
  g.clearRect(0, 0, c.width, c.height);
  g.fillStyle = "#6b7280"; g.font = "11px system-ui"; g.strokeStyle = "#eceef2";
  for (let z = 0; z <= d.zMax; z += 1) {
    g.beginPath(); g.moveTo(24, y(z)); g.lineTo(c.width, y(z)); g.stroke(); g.fillText(z + " m", 0, y(z) + 4);
  }
  g.fillText("height", 30, c.height - 4);
  const n = Math.max(1, f.agents.length), w = (c.width - 30) / n;
  f.agents.forEach(function (a, k) {
    const x = 30 + w * (k + 0.5), col = SL.color(a.id);
    if (a.slot) { g.strokeStyle = col; g.lineWidth = 1.5; g.beginPath(); g.arc(x, y(a.slot[2]), Math.min(6, w / 2), 0, 2 * Math.PI); g.stroke(); }
    g.fillStyle = col; g.beginPath(); g.arc(x, y(a.p[2]), Math.min(4, w / 2), 0, 2 * Math.PI); g.fill();
  });
  if (f.leader) { g.strokeStyle = "#b91c1c"; g.lineWidth = 2; g.beginPath(); g.moveTo(26, y(f.leader[2])); g.lineTo(c.width, y(f.leader[2])); g.stroke(); }
};

SL.draw.errors = function (st) {
  const h = st.hello, f = st.frame, thr = h.threshold_m;
  Object.keys(SL.draw.plots).forEach(function (id) {
    const c = SL.draw.plots[id], g = c.getContext("2d"), tr = st.tracks[id], col = SL.color(Number(id));
    const left = 34, right = c.width - 6, top = 20, bottom = c.height - 16;
    const t1 = f.t, t0 = t1 - h.plot_s;
    let yMax = 3 * thr;  // grows with the errors up to 10x the criterion; larger values are drawn clipped
    if (tr) tr.form.concat(tr.obs).forEach(function (v) { if (v !== null && v > yMax) yMax = Math.min(v, 10 * thr); });
    const X = function (t) { return left + (right - left) * (t - t0) / (t1 - t0); };
    const Y = function (v) { return bottom - (bottom - top) * Math.min(v, yMax) / yMax; };
    g.clearRect(0, 0, c.width, c.height);
    g.strokeStyle = "#d8dbe1"; g.strokeRect(left, top, right - left, bottom - top);
    g.fillStyle = "#6b7280"; g.font = "11px system-ui";
    g.fillText(yMax.toFixed(2) + " m", 0, top + 8); g.fillText("0", 20, bottom);
    g.fillText("−" + h.plot_s + " s", left, c.height - 3); g.fillText("now", right - 22, c.height - 3);
    g.strokeStyle = "#b91c1c"; g.setLineDash([5, 4]); g.lineWidth = 1;
    g.beginPath(); g.moveTo(left, Y(thr)); g.lineTo(right, Y(thr)); g.stroke(); g.setLineDash([]);
    g.fillStyle = "#b91c1c"; g.fillText(thr + " m", right - 40, Y(thr) - 3);
    const series = function (vals, dash, width) {
      if (!tr || tr.t.length < 2) return;
      g.strokeStyle = col; g.lineWidth = width; g.setLineDash(dash); g.beginPath();
      let started = false;
      for (let k = 0; k < tr.t.length; k++) {
        if (vals[k] === null || tr.t[k] < t0) continue;
        if (started) g.lineTo(X(tr.t[k]), Y(vals[k])); else { g.moveTo(X(tr.t[k]), Y(vals[k])); started = true; }
      }
      g.stroke(); g.setLineDash([]);
    };
    series(tr ? tr.obs : [], [4, 3], 1.2);
    series(tr ? tr.form : [], [], 1.8);
    const a = f.agents.find(function (x) { return String(x.id) === id; });
    g.fillStyle = col; g.font = "bold 12px system-ui";
    g.fillText("agent " + id + (a ? "   form " + (100 * a.form).toFixed(1) + " cm   obs " + (100 * a.obs).toFixed(1) + " cm" : "   (no data)"), left, 12);
  });
};
