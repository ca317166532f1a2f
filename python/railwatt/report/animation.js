// The animation of a railwatt run: tracks, substations with current bars, vehicles
// coloured by pantograph voltage, or (where a return is connected to earth) vehicles,
// substations and tracks coloured by rail potential. Data comes from the JSON element #rw-data; every name
// is set with textContent (never parsed as markup).
(function () {
  "use strict";
  var NS = "http://www.w3.org/2000/svg";
  var data = JSON.parse(document.getElementById("rw-data").textContent);
  var svg = document.getElementById("rw-map");
  var legend = document.getElementById("rw-legend");
  var tooltip = document.getElementById("rw-tooltip");
  var playButton = document.getElementById("rw-play");
  var speedSelect = document.getElementById("rw-speed");
  var slider = document.getElementById("rw-slider");
  var timeLabel = document.getElementById("rw-time");
  var colourSelect = document.getElementById("rw-colour");
  var BAR_MAX_PX = 60;
  var BAR_WIDTH_PX = 8;
  var VEHICLE_R_PX = 6;

  function el(name, attrs, parent) {
    var e = document.createElementNS(NS, name);
    for (var k in attrs) {
      if (Object.prototype.hasOwnProperty.call(attrs, k)) e.setAttribute(k, String(attrs[k]));
    }
    if (parent) parent.appendChild(e);
    return e;
  }

  function label(text, attrs, parent) {
    var t = el("text", attrs, parent);
    t.textContent = text;
    return t;
  }

  // "id — name" where the file gives a name other than the id: the tables name ids.
  function shownName(id, name) {
    return name && name !== id ? id + " — " + name : id;
  }

  // Position s_m on track k -> [x, y] in SVG pixels, linear in pos along the polyline.
  function pointAt(k, s) {
    var pts = data.tracks[k].pts;
    if (s <= pts[0][0]) return [pts[0][1], pts[0][2]];
    for (var i = 1; i < pts.length; i++) {
      if (s <= pts[i][0]) {
        var a = pts[i - 1], b = pts[i];
        var f = b[0] === a[0] ? 0 : (s - a[0]) / (b[0] - a[0]);
        return [a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])];
      }
    }
    var last = pts[pts.length - 1];
    return [last[1], last[2]];
  }

  function hexToRgb(h) {
    return [parseInt(h.slice(1, 3), 16), parseInt(h.slice(3, 5), 16), parseInt(h.slice(5, 7), 16)];
  }

  function scale(list) { return list.map(function (s) { return [s[0], hexToRgb(s[1])]; }); }
  var voltageStops = scale(data.colour);
  var railStops = data.rail ? scale(data.rail.colour) : null;
  // "u": pantograph voltage; "r": rail potential.
  var view = "u";
  var stops = voltageStops;

  function colour(u) { return colourBy(stops, u); }

  function colourBy(list, u) {
    if (u === null || u === undefined) return "#999999";
    if (u <= list[0][0]) return rgb(list[0][1]);
    for (var i = 1; i < list.length; i++) {
      if (u <= list[i][0]) {
        var a = list[i - 1], b = list[i];
        var f = b[0] === a[0] ? 1 : (u - a[0]) / (b[0] - a[0]);
        return rgb([0, 1, 2].map(function (c) { return a[1][c] + f * (b[1][c] - a[1][c]); }));
      }
    }
    return rgb(list[list.length - 1][1]);
  }

  function rgb(c) {
    return "rgb(" + Math.round(c[0]) + "," + Math.round(c[1]) + "," + Math.round(c[2]) + ")";
  }

  function fmt(v, unit, digits) {
    if (v === null || v === undefined) return "—";
    return v.toFixed(digits === undefined ? 1 : digits) + " " + unit;
  }

  // ---------------------------------------------------------------- label placement
  // The map's fixed labels (substations first, then OCPs, then tracks) each try their
  // spots in turn and take the first whose box stays inside the map and clear of every
  // label placed before; a label with no such spot is hidden (its name stays in the
  // title of its track or point).
  var staticLabels = [];
  var LABEL_GAP_PX = 1;

  // Spots along track k: below and above the line at its middle, then nearer its ends.
  function trackSpots(k, length) {
    var spots = [];
    [0.5, 0.35, 0.65, 0.2, 0.8].forEach(function (f) {
      var p = pointAt(k, f * length);
      spots.push([p[0], p[1] + 16, "middle"], [p[0], p[1] - 7, "middle"]);
    });
    return spots;
  }

  // Spots at offsets [dx, dy, anchor] from a point.
  function aroundSpots(x, y, offsets) {
    return offsets.map(function (o) { return [x + o[0], y + o[1], o[2] || "middle"]; });
  }

  function overlaps(a, b) {
    return a.x < b.x + b.width + LABEL_GAP_PX && b.x < a.x + a.width + LABEL_GAP_PX &&
      a.y < b.y + b.height + LABEL_GAP_PX && b.y < a.y + a.height + LABEL_GAP_PX;
  }

  function placeLabels(labels) {
    var placed = [];
    labels.slice().sort(function (a, b) { return a.rank - b.rank; }).forEach(function (l) {
      for (var i = 0; i < l.spots.length; i++) {
        var s = l.spots[i];
        l.node.setAttribute("x", s[0]);
        l.node.setAttribute("y", s[1]);
        l.node.setAttribute("text-anchor", s[2]);
        var b = l.node.getBBox();
        var inside = b.x >= 0 && b.y >= 0 && b.x + b.width <= W && b.y + b.height <= H;
        if (inside && !placed.some(function (p) { return overlaps(b, p); })) {
          placed.push(b);
          return;
        }
      }
      l.node.setAttribute("display", "none");
      l.node.classList.add("label-hidden");
    });
  }

  // ---------------------------------------------------------------- static drawing
  var W = data.view.width, H = data.view.height;
  svg.setAttribute("viewBox", "0 0 " + W + " " + H);
  svg.setAttribute("width", W);
  svg.setAttribute("height", H);

  var gTracks = el("g", { "class": "tracks" }, svg);
  data.tracks.forEach(function (t, k) {
    var pts = t.pts.map(function (p) { return p[1] + "," + p[2]; }).join(" ");
    var line = el("polyline", { "class": "track", points: pts, "data-index": k }, gTracks);
    line.setAttribute("data-track", t.id);
    var title = el("title", {}, line);
    title.textContent = shownName(t.id, t.name);
    if (data.tracks.length <= 60) {
      var length = t.pts[t.pts.length - 1][0];
      var mid = pointAt(k, 0.5 * length);
      var tl = label(shownName(t.id, t.name), { "class": "track-label", x: mid[0], y: mid[1] + 16, "text-anchor": "middle" }, gTracks);
      staticLabels.push({ node: tl, rank: 2, spots: trackSpots(k, length) });
    }
  });

  // Track k between positions s0 and s1 as polyline points.
  function piecePoints(k, s0, s1) {
    var pts = [pointAt(k, s0)];
    data.tracks[k].pts.forEach(function (p) { if (p[0] > s0 && p[0] < s1) pts.push([p[1], p[2]]); });
    pts.push(pointAt(k, s1));
    return pts.map(function (p) { return p[0] + "," + p[1]; }).join(" ");
  }

  var gRail = el("g", { "class": "rail-pieces", visibility: "hidden" }, svg);
  if (data.rail) {
    data.rail.pieces.forEach(function (pieces, k) {
      pieces.forEach(function (piece) {
        var line = el("polyline", { "class": "rail-piece", points: piecePoints(k, piece[0], piece[1]), "data-rail-v": piece[2] }, gRail);
        line.setAttribute("stroke", colourBy(railStops, piece[2]));
        el("title", {}, line).textContent = shownName(data.tracks[k].id, data.tracks[k].name) + ": rail potential up to " + fmt(piece[2], "V");
      });
    });
  }

  var gOcps = el("g", { "class": "ocps" }, svg);
  data.ocps.forEach(function (o) {
    var dot = el("circle", { "class": "ocp", cx: o.x, cy: o.y, r: 3 }, gOcps);
    el("title", {}, dot).textContent = shownName(o.id, o.name);
    if (data.ocps.length <= 40) {
      var ol = label(shownName(o.id, o.name), { "class": "ocp-label", x: o.x, y: o.y + 30, "text-anchor": "middle" }, gOcps);
      staticLabels.push({ node: ol, rank: 1, spots: aroundSpots(o.x, o.y, [[0, 30], [0, -10], [0, 44], [0, -24]]) });
    }
  });

  var maxCurrent = 0;
  data.substations.forEach(function (s) {
    s.i.forEach(function (i) { if (i !== null && Math.abs(i) > maxCurrent) maxCurrent = Math.abs(i); });
  });
  var gSubs = el("g", { "class": "substations" }, svg);
  var subBases = [];
  var subBars = data.substations.map(function (s, n) {
    subBases[n] = el("rect", { "class": "sub-base", x: s.x - BAR_WIDTH_PX / 2 - 2, y: s.y - 5, width: BAR_WIDTH_PX + 4, height: 3 }, gSubs);
    var bar = el("rect", { "class": "sub-bar", x: s.x - BAR_WIDTH_PX / 2, y: s.y - 6, width: BAR_WIDTH_PX, height: 0 }, gSubs);
    bar.setAttribute("data-substation", s.id);
    var sl = label(s.id, { "class": "sub-label", x: s.x + BAR_WIDTH_PX, y: s.y - 8 }, gSubs);
    staticLabels.push({ node: sl, rank: 0, spots: aroundSpots(s.x, s.y, [[BAR_WIDTH_PX, -8, "start"], [BAR_WIDTH_PX, 18, "start"], [-BAR_WIDTH_PX, -8, "end"], [-BAR_WIDTH_PX, 18, "end"]]) });
    hover(bar, "sub", n);
    return bar;
  });
  placeLabels(staticLabels);

  // A vehicle's arrays cover only the frames from v.f on where it is on the line.
  function at(v, key) {
    var j = frame - v.f;
    var a = v[key];
    return a && j >= 0 && j < a.length ? a[j] : null;
  }

  var gVeh = el("g", { "class": "vehicles" }, svg);
  var vehMarks = data.vehicles.map(function (v, n) {
    var g = el("g", { "class": "vehicle-group", visibility: "hidden" }, gVeh);
    var c = el("circle", { "class": "vehicle", r: VEHICLE_R_PX, cx: 0, cy: 0 }, g);
    c.setAttribute("data-vehicle", v.id);
    var t = label(v.id, { "class": "veh-label", x: 0, y: 0 }, g);
    hover(c, "veh", n);
    return { group: g, circle: c, text: t, shown: false };
  });

  drawLegend();

  // ---------------------------------------------------------------- state and render
  var frame = 0;
  var simTime = data.times.length ? data.times[0] : 0;
  var playing = false;
  var lastTick = null;
  var hovered = null;

  function render() {
    data.vehicles.forEach(function (v, n) {
      var m = vehMarks[n];
      var k = at(v, "k");
      var s = at(v, "s");
      if (k === null || k < 0 || s === null) {
        // Only touch the DOM when a shown vehicle leaves: most of a day's runs are not on the line.
        if (m.shown) {
          m.group.setAttribute("visibility", "hidden");
          m.shown = false;
        }
        return;
      }
      var p = pointAt(k, s);
      if (!m.shown) {
        m.group.setAttribute("visibility", "visible");
        m.shown = true;
      }
      m.circle.setAttribute("cx", p[0]);
      m.circle.setAttribute("cy", p[1]);
      m.circle.setAttribute("fill", colour(at(v, view)));
      m.text.setAttribute("x", p[0] + VEHICLE_R_PX + 2);
      m.text.setAttribute("y", p[1] - VEHICLE_R_PX - 2);
    });
    data.substations.forEach(function (s, n) {
      var i = s.i[frame];
      var h = maxCurrent > 0 && i !== null ? Math.abs(i) / maxCurrent * BAR_MAX_PX : 0;
      var bar = subBars[n];
      if (view === "r") subBases[n].setAttribute("fill", colour(s.r[frame]));
      bar.setAttribute("height", h);
      // Feeding: bar up from the track in red; taking energy back: down, in blue.
      if (i !== null && i < 0) {
        bar.setAttribute("y", s.y + 6);
        bar.setAttribute("fill", "#2166ac");
      } else {
        bar.setAttribute("y", s.y - 6 - h);
        bar.setAttribute("fill", "#d7301f");
      }
    });
    var t = data.times.length ? data.times[frame] : 0;
    timeLabel.textContent = "t = " + t.toFixed(1) + " s  (frame " + (frame + 1) + " of " + data.times.length + ")";
    slider.value = String(frame);
    if (hovered) showTooltip();
  }

  function setFrame(f) {
    frame = Math.max(0, Math.min(data.times.length - 1, f | 0));
    simTime = data.times[frame];
    render();
  }

  // Last frame whose time is <= t (binary search).
  function frameAt(t) {
    var lo = 0, hi = data.times.length - 1;
    if (t <= data.times[0]) return 0;
    while (lo < hi) {
      var mid = (lo + hi + 1) >> 1;
      if (data.times[mid] <= t) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  function tick(now) {
    if (!playing) return;
    if (lastTick !== null) simTime += (now - lastTick) / 1000 * Number(speedSelect.value);
    lastTick = now;
    var end = data.times[data.times.length - 1];
    if (simTime >= end) {
      simTime = end;
      frame = data.times.length - 1;
      render();
      pause();
      return;
    }
    var f = frameAt(simTime);
    if (f !== frame) {
      frame = f;
      render();
    }
    window.requestAnimationFrame(tick);
  }

  function play() {
    if (data.times.length < 2) return;
    if (frame >= data.times.length - 1) setFrame(0);
    playing = true;
    lastTick = null;
    playButton.textContent = "Pause";
    window.requestAnimationFrame(tick);
  }

  function pause() {
    playing = false;
    playButton.textContent = "Play";
  }

  // ---------------------------------------------------------------- hover
  function hover(node, kind, index) {
    node.addEventListener("mouseenter", function (ev) { hovered = { kind: kind, index: index }; place(ev); showTooltip(); });
    node.addEventListener("mousemove", place);
    node.addEventListener("mouseleave", function () { hovered = null; tooltip.hidden = true; });
  }

  function place(ev) {
    var box = svg.parentNode.getBoundingClientRect();
    tooltip.style.left = (ev.clientX - box.left + 14) + "px";
    tooltip.style.top = (ev.clientY - box.top + 14) + "px";
  }

  function showTooltip() {
    var lines;
    if (hovered.kind === "veh") {
      var v = data.vehicles[hovered.index];
      var k = at(v, "k");
      lines = [
        "vehicle " + v.id,
        "track " + (k !== null && k >= 0 ? shownName(data.tracks[k].id, data.tracks[k].name) : "—") + ", s = " + fmt(at(v, "s"), "m", 0),
        "speed " + fmt(at(v, "v"), "km/h"),
        "voltage " + fmt(at(v, "u"), "V"),
        "power " + fmt(at(v, "p"), "kW"),
        "current " + fmt(at(v, "i"), "A")
      ];
      if (v.r) lines.push("rail potential " + fmt(at(v, "r"), "V"));
      if (v.soc) lines.push("state of charge " + fmt(at(v, "soc"), "%"));
    } else {
      var s = data.substations[hovered.index];
      lines = ["substation " + s.id, "current " + fmt(s.i[frame], "A"), "busbar voltage " + fmt(s.ub[frame], "V")];
      if (s.r) lines.push("rail potential " + fmt(s.r[frame], "V"));
    }
    tooltip.textContent = lines.join("\n");
    tooltip.hidden = false;
  }

  // ---------------------------------------------------------------- legend
  function drawLegend() {
    while (legend.firstChild) legend.removeChild(legend.firstChild);
    var x0 = 20, x1 = 600, y = 8, h = 14;
    var lo = stops[0][0], hi = stops[stops.length - 1][0];
    var span = hi > lo ? hi - lo : 1;
    var defs = el("defs", {}, legend);
    var grad = el("linearGradient", { id: "rw-voltage-scale", x1: 0, x2: 1, y1: 0, y2: 0 }, defs);
    stops.forEach(function (s) {
      el("stop", { offset: (s[0] - lo) / span, "stop-color": rgb(s[1]) }, grad);
    });
    el("rect", { x: x0, y: y, width: x1 - x0, height: h, fill: "url(#rw-voltage-scale)", stroke: "#666" }, legend);
    var ticks = [];
    var lim = data.limits || {};
    if (view === "r") {
      ticks = [["", lo], ["earth", 0], ["", hi]];
      var lt = data.rail.long_term_v;
      if (lt !== null && lt < hi) ticks.push(["limit", lt], ["limit", -lt]);
    } else if (lim.umin1_v !== undefined) {
      ticks = [["Umin1", lim.umin1_v], ["Un", lim.un_v], ["Umax1", lim.umax1_v]];
      if (lim.umin2_v !== lim.umin1_v) ticks.unshift(["Umin2", lim.umin2_v]);
      ticks.push(["Umax2", lim.umax2_v]);
    } else {
      ticks = [["", lo], ["", hi]];
    }
    ticks.forEach(function (t) {
      var x = x0 + (t[1] - lo) / span * (x1 - x0);
      el("line", { x1: x, x2: x, y1: y + h, y2: y + h + 5, stroke: "#333" }, legend);
      label(t[1].toFixed(0) + " V", { x: x, y: y + h + 16, "text-anchor": "middle" }, legend);
      if (t[0]) label(t[0], { x: x, y: y + h + 29, "text-anchor": "middle" }, legend);
    });
    label(view === "r" ? "rail potential" : "pantograph voltage", { x: x1 + 8, y: y + h - 2 }, legend);
  }

  function setView(v) {
    view = v === "r" && data.rail ? "r" : "u";
    stops = view === "r" ? railStops : voltageStops;
    gRail.setAttribute("visibility", view === "r" ? "visible" : "hidden");
    if (view === "u") subBases.forEach(function (b) { b.removeAttribute("fill"); });
    drawLegend();
    render();
  }

  // ---------------------------------------------------------------- controls
  var speeds = [1, 2, 5, 10, 20, 50, 100, 200, 500];
  var duration = data.times.length ? data.times[data.times.length - 1] - data.times[0] : 0;
  var preferred = speeds.filter(function (s) { return s >= duration / 40; })[0] || speeds[speeds.length - 1];
  speeds.forEach(function (s) {
    var o = document.createElement("option");
    o.value = String(s);
    o.textContent = s + "×";
    if (s === preferred) o.selected = true;
    speedSelect.appendChild(o);
  });
  slider.max = String(Math.max(0, data.times.length - 1));
  slider.addEventListener("input", function () { setFrame(Number(slider.value)); });
  playButton.addEventListener("click", function () { if (playing) pause(); else play(); });
  if (colourSelect) colourSelect.addEventListener("change", function () { setView(colourSelect.value); });

  window.railwattAnimation = {
    frame: function () { return frame; },
    setFrame: setFrame,
    play: play,
    pause: pause,
    playing: function () { return playing; },
    setView: setView
  };
  if (data.times.length) setFrame(0);
})();
