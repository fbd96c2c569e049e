"""The viewer page's style sheet and script, inlined into every page (no CDN, no server).

The script reads the JSON embedded in ``<script id="ltplan-data">`` (:func:`ltplan.viewer.data.page_data`)
and draws, on one shared time: the map (road, trails, plans, ego and obstacle footprints) on a
canvas, and one canvas per time plot with a cursor. ``window.ltplanViewer`` exposes
``state()`` (the time, slider index and the ego poses drawn last), ``setIndex(k)``,
``setTime(t)``, ``play()``, ``pause()`` and ``fitAll()`` for tests and the console.
Poses between two logged steps are interpolated linearly in time (heading along the shorter
arc); the plan shown is the one made at the last step at or before the current time.
"""

CSS = r"""
*{box-sizing:border-box}
body{font-family:system-ui,sans-serif;margin:0;padding:10px 14px;color:#222;background:#fafafa}
h1{font-size:17px;margin:0 0 6px 0}
#legend{display:flex;flex-wrap:wrap;gap:6px 16px;margin:4px 0 8px 0;font-size:13px}
.run{display:flex;align-items:center;gap:6px;cursor:pointer;user-select:none}
.run.off{opacity:.35}
.sw{width:22px;height:10px;border-radius:2px;display:inline-block}
.meta{color:#666;font-size:12px}
.note{color:#a05a00;font-size:12px}
#controls{display:flex;align-items:center;gap:10px;margin:6px 0;font-size:13px;flex-wrap:wrap}
#controls button{font-size:13px;padding:3px 10px;min-width:70px}
#slider{flex:1;min-width:240px}
#time{font-variant-numeric:tabular-nums;min-width:120px}
#map{width:100%;height:300px;background:#fff;border:1px solid #ccc;display:block;cursor:grab}
#plots{display:grid;grid-template-columns:repeat(auto-fill,minmax(420px,1fr));gap:8px;margin-top:8px}
.plot{width:100%;height:170px;background:#fff;border:1px solid #ccc;display:block;cursor:crosshair}
#foot{color:#777;font-size:11px;margin-top:8px}
"""

JS = r"""
(function () {
'use strict';
var D = JSON.parse(document.getElementById('ltplan-data').textContent);
var COLORS = ['#1f77b4', '#d62728', '#2ca02c', '#ff7f0e', '#9467bd', '#8c564b', '#e377c2', '#17becf',
              '#7f7f7f', '#bcbd22'];
var DASHES = [[], [7, 3], [2, 3], [9, 3, 2, 3]];
var runs = D.runs;
runs.forEach(function (r, i) { r.color = COLORS[i % COLORS.length]; r.visible = true; });

// the shared time grid: every logged time of every run
var times = [];
runs.forEach(function (r) { r.t.forEach(function (v) { times.push(v); }); });
times = Array.from(new Set(times)).sort(function (a, b) { return a - b; });
var tMin = times[0], tMax = times[times.length - 1];
var cur = {t: tMin};
var playing = false, speed = 1, lastFrame = null;
var view = {follow: true, scale: 9, cx: 0, cy: 0, plans: true, trails: true};
var drawn = [];
var $ = function (id) { return document.getElementById(id); };

function idxAt(arr, t) {  // largest i with arr[i] <= t; 0 before the start
  if (!(t >= arr[0])) return 0;
  var lo = 0, hi = arr.length - 1;
  while (lo < hi) { var m = (lo + hi + 1) >> 1; if (arr[m] <= t + 1e-9) lo = m; else hi = m - 1; }
  return lo;
}
function angLerp(a, b, f) { var d = b - a; d = Math.atan2(Math.sin(d), Math.cos(d)); return a + f * d; }
function fracAt(arr, i, t) {
  if (i >= arr.length - 1 || !(t > arr[i])) return 0;
  return Math.min(1, (t - arr[i]) / (arr[i + 1] - arr[i]));
}
function lerp(a, i, f) {
  if (f === 0 || a[i + 1] === null || a[i + 1] === undefined) return a[i];
  return a[i] + f * (a[i + 1] - a[i]);
}
function poseAt(r, t) {
  var i = idxAt(r.t, t), f = fracAt(r.t, i, t);
  return {i: i, x: lerp(r.x, i, f), y: lerp(r.y, i, f), h: f ? angLerp(r.heading[i], r.heading[i + 1], f) : r.heading[i],
          ended: t > r.t[r.t.length - 1] + 1e-9};
}
function valueAt(r, col, t) {
  var a = r.series[col]; if (!a) return null;
  var i = idxAt(r.t, t); return lerp(a, i, fracAt(r.t, i, t));
}

// ---------------------------------------------------------------- legend and controls
function buildLegend() {
  var box = $('legend');
  runs.forEach(function (r) {
    var el = document.createElement('div'); el.className = 'run'; el.title = 'click to hide/show ' + r.csv;
    var sw = document.createElement('span'); sw.className = 'sw'; sw.style.background = r.color; el.appendChild(sw);
    var nm = document.createElement('b'); nm.textContent = r.name; el.appendChild(nm);
    var meta = document.createElement('span'); meta.className = 'meta';
    meta.textContent = [r.planner, r.vehicle, r.closed_loop ? 'closed loop' : '', r.outcome].filter(Boolean).join(', ');
    el.appendChild(meta);
    r.notes.forEach(function (n) { var s = document.createElement('span'); s.className = 'note'; s.textContent = n; el.appendChild(s); });
    var live = document.createElement('span'); live.className = 'meta'; el.appendChild(live); r.liveEl = live;
    el.addEventListener('click', function () { r.visible = !r.visible; el.classList.toggle('off', !r.visible); renderPlots(); draw(); });
    box.appendChild(el);
  });
}
function setTime(t, keepPlaying) {
  cur.t = Math.max(tMin, Math.min(tMax, t));
  if (!keepPlaying) pause();
  $('slider').value = idxAt(times, cur.t);
  draw();
}
function setIndex(k) { k = Math.max(0, Math.min(times.length - 1, Math.round(k))); setTime(times[k]); }
function play() {
  if (cur.t >= tMax) cur.t = tMin;
  playing = true; lastFrame = null; $('play').textContent = 'pause'; requestAnimationFrame(tick);
}
function pause() { playing = false; $('play').textContent = 'play'; }
function tick(now) {
  if (!playing) return;
  if (lastFrame !== null) {
    cur.t += (now - lastFrame) / 1000 * speed;
    if (cur.t >= tMax) { cur.t = tMax; pause(); }
    $('slider').value = idxAt(times, cur.t);
    draw();
  }
  lastFrame = now;
  if (playing) requestAnimationFrame(tick);
}
function buildControls() {
  var s = $('slider'); s.min = 0; s.max = times.length - 1; s.step = 1; s.value = 0;
  s.addEventListener('input', function () { setTime(times[+s.value]); });
  $('play').addEventListener('click', function () { if (playing) pause(); else play(); });
  $('speed').addEventListener('change', function () { speed = +$('speed').value; });
  $('follow').addEventListener('change', function () { view.follow = $('follow').checked; draw(); });
  $('plans').addEventListener('change', function () { view.plans = $('plans').checked; draw(); });
  $('trails').addEventListener('change', function () { view.trails = $('trails').checked; draw(); });
  $('fit').addEventListener('click', fitAll);
  document.addEventListener('keydown', function (e) {
    var tag = e.target.tagName;  // buttons, boxes and menus keep their own keys
    if (tag === 'SELECT' || tag === 'BUTTON' || (tag === 'INPUT' && e.target.type !== 'range')) return;
    if (e.key === ' ') { e.preventDefault(); if (playing) pause(); else play(); }
    else if (e.key === 'ArrowRight' || e.key === 'ArrowLeft') {
      if (e.target === s) return;  // the slider moves itself
      e.preventDefault(); setIndex(idxAt(times, cur.t) + (e.key === 'ArrowRight' ? 1 : -1));
    }
  });
}

// ---------------------------------------------------------------- the map
var map = $('map'), mctx = map.getContext('2d');
function sizeCanvas(c) {
  var dpr = window.devicePixelRatio || 1, w = c.clientWidth, h = c.clientHeight;
  if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) { c.width = Math.round(w * dpr); c.height = Math.round(h * dpr); }
  var ctx = c.getContext('2d'); ctx.setTransform(dpr, 0, 0, dpr, 0, 0); return [w, h];
}
function bounds() {
  var xs = [], ys = [];
  runs.forEach(function (r) { xs = xs.concat(r.x); ys = ys.concat(r.y); });
  var fin = function (v) { return v !== null && isFinite(v); };
  xs = xs.filter(fin); ys = ys.filter(fin);
  return [Math.min.apply(null, xs), Math.max.apply(null, xs), Math.min.apply(null, ys), Math.max.apply(null, ys)];
}
function fitAll() {
  var b = bounds(), w = map.clientWidth, h = map.clientHeight, m = 8;
  view.cx = (b[0] + b[1]) / 2; view.cy = (b[2] + b[3]) / 2;
  view.scale = Math.min(w / (b[1] - b[0] + 2 * m), h / (b[3] - b[2] + 2 * m));
  view.follow = false; $('follow').checked = false; draw();
}
function W2S(x, y, w, h) { return [w / 2 + (x - view.cx) * view.scale, h / 2 - (y - view.cy) * view.scale]; }
function polyline(ctx, xs, ys, w, h, upto) {
  var n = upto === undefined ? xs.length : upto + 1, pen = false;
  ctx.beginPath();
  for (var i = 0; i < n; i++) {
    if (xs[i] === null || ys[i] === null) { pen = false; continue; }
    var p = W2S(xs[i], ys[i], w, h);
    if (pen) ctx.lineTo(p[0], p[1]); else { ctx.moveTo(p[0], p[1]); pen = true; }
  }
  ctx.stroke();
}
function box(ctx, x, y, h, len, wid, w, hh) {
  var c = Math.cos(h), s = Math.sin(h), pts = [[len / 2, -wid / 2], [len / 2, wid / 2], [-len / 2, wid / 2], [-len / 2, -wid / 2]];
  ctx.beginPath();
  pts.forEach(function (q, k) {
    var p = W2S(x + c * q[0] - s * q[1], y + s * q[0] + c * q[1], w, hh);
    if (k) ctx.lineTo(p[0], p[1]); else ctx.moveTo(p[0], p[1]);
  });
  ctx.closePath();
}
function drawRoad(ctx, w, h) {
  var rd = D.road;
  if (rd.left && rd.right) {
    ctx.beginPath();
    var L = rd.left, R = rd.right, i, p;
    for (i = 0; i < L[0].length; i++) { p = W2S(L[0][i], L[1][i], w, h); if (i) ctx.lineTo(p[0], p[1]); else ctx.moveTo(p[0], p[1]); }
    for (i = R[0].length - 1; i >= 0; i--) { p = W2S(R[0][i], R[1][i], w, h); ctx.lineTo(p[0], p[1]); }
    ctx.closePath(); ctx.fillStyle = '#e4e4e4'; ctx.fill();
    ctx.strokeStyle = '#444'; ctx.lineWidth = 1.5; ctx.setLineDash([]);
    polyline(ctx, L[0], L[1], w, h); polyline(ctx, R[0], R[1], w, h);
  }
  ctx.strokeStyle = '#999'; ctx.lineWidth = 1; ctx.setLineDash([10, 8]);
  polyline(ctx, rd.centre[0], rd.centre[1], w, h);
  ctx.setLineDash([]);
}
function draw() {
  var wh = sizeCanvas(map), w = wh[0], h = wh[1], ctx = mctx, t = cur.t;
  var poses = runs.map(function (r) { return poseAt(r, t); });
  if (view.follow) {
    var vis = poses.filter(function (p, k) { return runs[k].visible; });
    if (!vis.length) vis = poses;
    view.cx = vis.reduce(function (a, p) { return a + p.x; }, 0) / vis.length;
    view.cy = vis.reduce(function (a, p) { return a + p.y; }, 0) / vis.length;
  }
  ctx.clearRect(0, 0, w, h);
  drawRoad(ctx, w, h);
  // obstacles at this instant (identical ones of several runs drawn once)
  var seen = {};
  runs.forEach(function (r, k) {
    if (!r.visible) return;
    r.obstacles.forEach(function (o) {
      var i = poses[k].i, f = fracAt(r.t, i, t), x = lerp(o.x, i, f), y = lerp(o.y, i, f);
      if (x === null || y === null) return;
      var key = [o.name, x.toFixed(2), y.toFixed(2)].join('|'); if (seen[key]) return; seen[key] = 1;
      box(ctx, x, y, o.heading[i], o.size[0], o.size[1], w, h);
      ctx.fillStyle = o.size_known ? '#777' : 'rgba(120,120,120,.45)'; ctx.fill();
      ctx.strokeStyle = '#333'; ctx.lineWidth = 1; ctx.stroke();
      var p = W2S(x, y, w, h); ctx.fillStyle = '#333'; ctx.font = '11px sans-serif'; ctx.textAlign = 'center';
      ctx.fillText(o.name, p[0], p[1] - o.size[1] / 2 * view.scale - 5);
    });
  });
  drawn = [];
  runs.forEach(function (r, k) {
    var p = poses[k];
    if (!r.visible) return;
    if (view.trails) { ctx.strokeStyle = r.color; ctx.globalAlpha = 0.45; ctx.lineWidth = 1.5; polyline(ctx, r.x, r.y, w, h, p.i); ctx.globalAlpha = 1; }
    if (view.plans && r.plan) {
      var px = r.plan.x[p.i], py = r.plan.y[p.i];
      ctx.strokeStyle = r.color; ctx.lineWidth = 2; ctx.setLineDash([6, 4]); polyline(ctx, px, py, w, h); ctx.setLineDash([]);
      ctx.fillStyle = r.color;
      for (var n = 0; n < px.length; n++) {
        if (px[n] === null) continue;
        var q = W2S(px[n], py[n], w, h); ctx.beginPath(); ctx.arc(q[0], q[1], 2.2, 0, 2 * Math.PI); ctx.fill();
      }
    }
    box(ctx, p.x, p.y, p.h, r.size[0], r.size[1], w, h);
    ctx.globalAlpha = p.ended ? 0.25 : 0.6; ctx.fillStyle = r.color; ctx.fill(); ctx.globalAlpha = 1;
    ctx.strokeStyle = r.color; ctx.lineWidth = 1.5; ctx.stroke();
    var nose = W2S(p.x + Math.cos(p.h) * r.size[0] / 2, p.y + Math.sin(p.h) * r.size[0] / 2, w, h), c0 = W2S(p.x, p.y, w, h);
    ctx.strokeStyle = '#000'; ctx.beginPath(); ctx.moveTo(c0[0], c0[1]); ctx.lineTo(nose[0], nose[1]); ctx.stroke();
    drawn.push({name: r.name, step: p.i, x: p.x, y: p.y, heading: p.h, ended: p.ended,
                plan_nodes: view.plans && r.plan ? r.plan.x[p.i].length : 0});
    var v = valueAt(r, 'speed', t);
    r.liveEl.textContent = p.ended ? '(ended)' : (v === null ? '' : 'v = ' + v.toFixed(1) + ' m/s');
  });
  // scale bar and clock
  var bar = niceStep(80 / view.scale);
  ctx.strokeStyle = '#000'; ctx.lineWidth = 2; ctx.beginPath(); ctx.moveTo(12, h - 14); ctx.lineTo(12 + bar * view.scale, h - 14); ctx.stroke();
  ctx.fillStyle = '#000'; ctx.font = '11px sans-serif'; ctx.textAlign = 'left'; ctx.fillText(bar + ' m', 14, h - 20);
  ctx.textAlign = 'right'; ctx.font = '13px sans-serif'; ctx.fillText('t = ' + t.toFixed(2) + ' s', w - 10, 18);
  $('time').textContent = 't = ' + t.toFixed(2) + ' / ' + tMax.toFixed(2) + ' s';
  drawCursors();
}
function tickLabel(v, step) {  // v rounded to the decimals of the tick step
  var d = Math.max(0, Math.min(10, -Math.floor(Math.log10(step) + 1e-9)));
  return Math.abs(v) < step * 1e-6 ? '0' : v.toFixed(d);
}
function niceStep(x) {
  var e = Math.pow(10, Math.floor(Math.log10(x))), m = x / e;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * e;
}
function setupMapMouse() {
  var drag = null;
  map.addEventListener('mousedown', function (e) { drag = [e.clientX, e.clientY, view.cx, view.cy]; map.style.cursor = 'grabbing'; });
  window.addEventListener('mouseup', function () { drag = null; map.style.cursor = 'grab'; });
  window.addEventListener('mousemove', function (e) {
    if (!drag) return;
    view.follow = false; $('follow').checked = false;
    view.cx = drag[2] - (e.clientX - drag[0]) / view.scale; view.cy = drag[3] + (e.clientY - drag[1]) / view.scale; draw();
  });
  map.addEventListener('wheel', function (e) { e.preventDefault(); view.scale *= Math.exp(-e.deltaY * 0.0015); draw(); }, {passive: false});
}

// ---------------------------------------------------------------- time plots
var plots = [];
var PAD = {l: 58, r: 10, t: 20, b: 24};
function buildPlots() {
  var box = $('plots');
  D.channels.forEach(function (ch) {
    var c = document.createElement('canvas'); c.className = 'plot'; box.appendChild(c);
    var pl = {ch: ch, canvas: c, bg: document.createElement('canvas')};
    var pick = function (e) {
      var r = c.getBoundingClientRect(), x = e.clientX - r.left;
      setTime(tMin + (x - PAD.l) / (r.width - PAD.l - PAD.r) * (tMax - tMin));
    };
    var down = false;
    c.addEventListener('mousedown', function (e) { down = true; pick(e); });
    window.addEventListener('mouseup', function () { down = false; });
    c.addEventListener('mousemove', function (e) { if (down) pick(e); });
    plots.push(pl);
  });
}
function renderPlots() {
  plots.forEach(function (pl) {
    var c = pl.canvas, wh = sizeCanvas(c), w = wh[0], h = wh[1], dpr = window.devicePixelRatio || 1;
    pl.bg.width = c.width; pl.bg.height = c.height;
    var ctx = pl.bg.getContext('2d'); ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    var lo = Infinity, hi = -Infinity;
    runs.forEach(function (r) {
      if (!r.visible) return;
      pl.ch.lines.forEach(function (ln) { (r.series[ln.col] || []).forEach(function (v) { if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }); });
    });
    if (!isFinite(lo)) { lo = -1; hi = 1; }
    if (hi - lo < 1e-9) { lo -= 1; hi += 1; }
    var m = 0.06 * (hi - lo); lo -= m; hi += m;
    var X = function (t) { return PAD.l + (t - tMin) / (tMax - tMin || 1) * (w - PAD.l - PAD.r); };
    var Y = function (v) { return h - PAD.b - (v - lo) / (hi - lo) * (h - PAD.t - PAD.b); };
    pl.X = X; pl.Y = Y;
    ctx.fillStyle = '#fff'; ctx.fillRect(0, 0, w, h);
    ctx.font = '10px sans-serif'; ctx.fillStyle = '#444'; ctx.strokeStyle = '#eee'; ctx.lineWidth = 1;
    var st = niceStep((hi - lo) / 4), v, k;
    ctx.textAlign = 'right';
    for (k = Math.ceil(lo / st); k * st <= hi; k++) {  // ticks at integer multiples: no drift
      v = k * st;
      ctx.beginPath(); ctx.moveTo(PAD.l, Y(v)); ctx.lineTo(w - PAD.r, Y(v)); ctx.stroke();
      ctx.fillText(tickLabel(v, st), PAD.l - 4, Y(v) + 3);
    }
    var ts = niceStep((tMax - tMin) / 8 || 1);
    ctx.textAlign = 'center';
    for (k = Math.ceil(tMin / ts); k * ts <= tMax + 1e-9; k++) {
      v = k * ts;
      ctx.beginPath(); ctx.moveTo(X(v), PAD.t); ctx.lineTo(X(v), h - PAD.b); ctx.stroke();
      ctx.fillText(tickLabel(v, ts), X(v), h - PAD.b + 12);
    }
    ctx.strokeStyle = '#999'; ctx.strokeRect(PAD.l, PAD.t, w - PAD.l - PAD.r, h - PAD.t - PAD.b);
    ctx.textAlign = 'left'; ctx.font = 'bold 11px sans-serif'; ctx.fillStyle = '#222';
    ctx.fillText(pl.ch.title + ' [' + pl.ch.unit + ']', PAD.l, 13);
    ctx.font = '10px sans-serif'; ctx.textAlign = 'right'; ctx.fillText('t [s]', w - PAD.r, h - 2);
    var lx = w - PAD.r - 4;
    pl.ch.lines.slice().reverse().forEach(function (ln, jr) {
      if (!ln.label) return;
      var j = pl.ch.lines.length - 1 - jr;
      ctx.textAlign = 'right'; ctx.fillStyle = '#222'; ctx.fillText(ln.label, lx, 13);
      var tw = ctx.measureText(ln.label).width;
      ctx.strokeStyle = '#222'; ctx.setLineDash(DASHES[j % DASHES.length]); ctx.beginPath();
      ctx.moveTo(lx - tw - 24, 10); ctx.lineTo(lx - tw - 3, 10); ctx.stroke(); ctx.setLineDash([]);
      lx -= tw + 34;
    });
    ctx.save(); ctx.beginPath(); ctx.rect(PAD.l, PAD.t, w - PAD.l - PAD.r, h - PAD.t - PAD.b); ctx.clip();
    runs.forEach(function (r) {
      if (!r.visible) return;
      pl.ch.lines.forEach(function (ln, j) {
        var a = r.series[ln.col]; if (!a) return;
        ctx.strokeStyle = r.color; ctx.lineWidth = 1.4; ctx.setLineDash(DASHES[j % DASHES.length]);
        ctx.beginPath(); var pen = false;
        for (var i = 0; i < a.length; i++) {
          if (a[i] === null) { pen = false; continue; }
          if (pen) ctx.lineTo(X(r.t[i]), Y(a[i])); else { ctx.moveTo(X(r.t[i]), Y(a[i])); pen = true; }
        }
        ctx.stroke();
      });
    });
    ctx.restore(); ctx.setLineDash([]);
  });
  drawCursors();
}
function drawCursors() {
  plots.forEach(function (pl) {
    if (!pl.X) return;
    var c = pl.canvas, ctx = c.getContext('2d'), dpr = window.devicePixelRatio || 1;
    var w = c.width / dpr, h = c.height / dpr;
    ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.drawImage(pl.bg, 0, 0); ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    var x = pl.X(cur.t);
    ctx.strokeStyle = '#000'; ctx.lineWidth = 1; ctx.beginPath(); ctx.moveTo(x, PAD.t); ctx.lineTo(x, h - PAD.b); ctx.stroke();
    runs.forEach(function (r) {
      if (!r.visible || cur.t > r.t[r.t.length - 1] + 1e-9) return;
      pl.ch.lines.forEach(function (ln) {
        var v = valueAt(r, ln.col, cur.t); if (v === null) return;
        ctx.fillStyle = r.color; ctx.beginPath(); ctx.arc(pl.X(cur.t), pl.Y(v), 3, 0, 2 * Math.PI); ctx.fill();
      });
    });
  });
}

// ---------------------------------------------------------------- start
document.title = D.title;
$('title').textContent = D.title;
$('foot').textContent = 'road: ' + (D.road.source === 'side file' ? 'edges and reference line from the plan side file'
  : 'reference line recovered from the run CSV (no side file)') + '. Drag the map to pan, wheel to zoom; '
  + 'space: play/pause, arrow keys: step; click a plot to jump; click a run to hide it. Dashed line with dots: '
  + 'the plan made at this step.';
buildLegend(); buildControls(); setupMapMouse(); buildPlots();
view.scale = Math.max(2, Math.min(14, map.clientWidth / 110));
renderPlots(); draw();
window.addEventListener('resize', function () { renderPlots(); draw(); });
window.ltplanViewer = {
  state: function () { return {t: cur.t, index: idxAt(times, cur.t), n_times: times.length, playing: playing,
                               view: {cx: view.cx, cy: view.cy, scale: view.scale}, egos: JSON.parse(JSON.stringify(drawn))}; },
  setIndex: setIndex, setTime: setTime, play: play, pause: pause, fitAll: fitAll,
  setSpeed: function (s) { speed = s; }
};
})();
"""
