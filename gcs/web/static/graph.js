// Swarmlink web view: the communication graph in SVG. An arrow j -> i means agent i hears agent j
// (w_ij > 0); dashed red arrows from the leader are the pins (b_i > 0). Each node says which topology
// version its agent runs; grey nodes are gone (liveliness token lost), orange ones cannot reach the leader.
"use strict";

SL.graph = {};

SL.graph.svg = function (tag, attrs, text) {
  const el = document.createElementNS("http://www.w3.org/2000/svg", tag);
  Object.keys(attrs).forEach(function (k) { el.setAttribute(k, attrs[k]); });
  if (text !== undefined) el.textContent = text;
  return el;
};

SL.graph.render = function (t) {
  const svg = document.getElementById("graph"), mk = SL.graph.svg;
  svg.innerHTML = "";
  const note = document.getElementById("topo-note");
  if (!t.reachable) {
    note.textContent = t.error || "no topology";
    note.className = "note bad";
    SL.state.graph = null;
    return;
  }
  document.getElementById("topo-version").textContent =
    "version " + t.version + (t.forced ? "  (FORCED: no spanning tree)" : "");
  const msgs = [];
  if (t.cut_off_alive.length) msgs.push("cut off from the leader: agents " + t.cut_off_alive.join(", "));
  if (t.lost.agent.length) msgs.push("gone: agents " + t.lost.agent.join(", "));
  note.textContent = msgs.concat(t.notes || []).join("\n") || "every live agent can reach the leader";
  note.className = msgs.length ? "note bad" : "note ok";
  const defs = mk("defs", {});
  [["arrow", "#374151"], ["arrow-pin", "#b91c1c"]].forEach(function (m) {
    const marker = mk("marker", {id: m[0], viewBox: "0 0 10 10", refX: 10, refY: 5, markerWidth: 7, markerHeight: 7, orient: "auto-start-reverse"});
    marker.appendChild(mk("path", {d: "M 0 0 L 10 5 L 0 10 z", fill: m[1]}));
    defs.appendChild(marker);
  });
  svg.appendChild(defs);
  const n = t.ids.length, R = n > 12 ? 135 : 115, rNode = n > 16 ? 11 : 17, pos = {};
  t.ids.forEach(function (id, k) {
    const a = 2 * Math.PI * k / n;
    pos[id] = [R * Math.cos(a), -R * Math.sin(a)];  // agent 1 on the right, counter-clockwise
  });
  pos.L = [0, 0];
  const shorten = function (a, b, ra, rb) {
    const dx = b[0] - a[0], dy = b[1] - a[1], d = Math.hypot(dx, dy) || 1;
    return [a[0] + dx * ra / d, a[1] + dy * ra / d, b[0] - dx * rb / d, b[1] - dy * rb / d];
  };
  const both = {};
  t.edges.forEach(function (e) { both[e.from + ">" + e.to] = true; });
  const edges = [], pins = [];
  t.edges.forEach(function (e) {
    const a = pos[e.from], b = pos[e.to];
    let s = shorten(a, b, rNode + 2, rNode + 4);
    if (both[e.to + ">" + e.from]) {  // a pair both ways: offset the two arrows
      const dx = b[0] - a[0], dy = b[1] - a[1], d = Math.hypot(dx, dy) || 1, ox = -dy / d * 5, oy = dx / d * 5;
      s = [s[0] + ox, s[1] + oy, s[2] + ox, s[3] + oy];
    }
    svg.appendChild(mk("line", {x1: s[0], y1: s[1], x2: s[2], y2: s[3], stroke: "#374151", "stroke-width": 1.6,
                                "marker-end": "url(#arrow)", class: "edge", "data-from": e.from, "data-to": e.to, "data-w": e.w}));
    const mx = (s[0] + s[2]) / 2, my = (s[1] + s[3]) / 2;
    svg.appendChild(mk("text", {x: mx + 4, y: my - 4, fill: "#374151", class: "weight"}, String(e.w)));
    edges.push([e.to, e.from, e.w]);
  });
  t.pins.forEach(function (p) {
    const s = shorten(pos.L, pos[p.to], 16, rNode + 4);
    svg.appendChild(mk("line", {x1: s[0], y1: s[1], x2: s[2], y2: s[3], stroke: "#b91c1c", "stroke-width": 1.8,
                                "stroke-dasharray": "5 3", "marker-end": "url(#arrow-pin)", class: "pin", "data-to": p.to, "data-b": p.b}));
    svg.appendChild(mk("text", {x: (s[0] + s[2]) / 2 + 4, y: (s[1] + s[3]) / 2 + 12, fill: "#b91c1c"}, "b=" + p.b));
    pins.push([p.to, p.b]);
  });
  svg.appendChild(mk("circle", {cx: 0, cy: 0, r: 15, fill: "#fee2e2", stroke: "#b91c1c", "stroke-width": 2, class: "leader-node"}));
  svg.appendChild(mk("text", {x: 0, y: 4, "text-anchor": "middle", fill: "#b91c1c", "font-weight": 700}, "L"));
  const nodes = {};
  t.ids.forEach(function (id) {
    const alive = t.alive.agent.indexOf(id) >= 0, lost = t.lost.agent.indexOf(id) >= 0;
    const cut = t.cut_off_alive.indexOf(id) >= 0, runs = t.applied[String(id)];
    const fill = lost ? "#e5e7eb" : (cut ? "#fed7aa" : "#fff");
    const stroke = lost ? "#9ca3af" : (alive ? SL.color(id) : "#9ca3af");
    const p = pos[id];
    svg.appendChild(mk("circle", {cx: p[0], cy: p[1], r: rNode, fill: fill, stroke: stroke, "stroke-width": 2.5,
                                  "stroke-dasharray": lost ? "4 3" : "none", class: "node", "data-id": id,
                                  "data-alive": alive, "data-lost": lost, "data-cut": cut}));
    svg.appendChild(mk("text", {x: p[0], y: p[1] + 4, "text-anchor": "middle", "font-weight": 700}, String(id)));
    const lx = p[0] * (1 + (rNode + 14) / R), ly = p[1] * (1 + (rNode + 14) / R) + 4;
    svg.appendChild(mk("text", {x: lx, y: ly, "text-anchor": "middle", fill: runs === t.version ? "#15803d" : "#b45309",
                                class: "runs", "data-id": id}, runs === undefined ? "v?" : "v" + runs));
    nodes[id] = {alive: alive, lost: lost, cut: cut, runs: runs === undefined ? null : runs};
  });
  SL.state.graph = {version: t.version, edges: edges, pins: pins, nodes: nodes};
};
