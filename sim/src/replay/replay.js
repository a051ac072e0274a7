// Replay of one ra-mpcc run (data in #replay-data, written by canal_sim::replay).
// Contract with the browser test: `#t=SECONDS` selects the time (`&play=1` starts playing,
// `&follow=1` follows the ego); after every draw #status has
// data-state="ok", data-t,
// data-canvas ([left, top, width, height] of the scene canvas in page CSS px) and
// data-transform ([ox, oy, s]: world (x, y) is at canvas pixel (ox + s x, oy - s y)).
(function () {
  'use strict';

  var REGIONS = ['head-on', 'overtaking', 'crossing from starboard', 'crossing from port', 'no encounter'];
  var CONTROLLED_RGB = [null, [200, 0, 60], [120, 60, 0], [120, 0, 160]];
  var OBSTACLE_RGB = [0, 150, 0];
  var WATER = [223, 236, 248], QUAY = [45, 45, 45], UNKNOWN = [150, 150, 150];

  function rgb(c, a) { return a === undefined ? 'rgb(' + c.join(',') + ')' : 'rgba(' + c.join(',') + ',' + a + ')'; }
  function undelta(a, scale) {
    var out = new Float64Array(a.length), acc = 0;
    for (var i = 0; i < a.length; i++) { acc += a[i]; out[i] = acc / scale; }
    return out;
  }
  // Index of the last element of the sorted array `a` that is <= v (-1 if none).
  function lastAtOrBefore(a, v) {
    var lo = 0, hi = a.length - 1, best = -1;
    while (lo <= hi) {
      var mid = (lo + hi) >> 1;
      if (a[mid] <= v + 1e-9) { best = mid; lo = mid + 1; } else { hi = mid - 1; }
    }
    return best;
  }

  var D = JSON.parse(document.getElementById('replay-data').textContent);
  var EGO = D.ego_rgb;
  var T = undelta(D.t_ms, 1000);
  var n = T.length;
  var tEnd = T[n - 1];

  // Vessel tracks: per vessel arrays of length n (NaN where absent).
  var vessels = D.vessels.map(function (v, idx) {
    var x = new Float64Array(n).fill(NaN), y = new Float64Array(n).fill(NaN), psi = new Float64Array(n).fill(NaN);
    var px = undelta(v.x, 100), py = undelta(v.y, 100), pp = undelta(v.psi, 1000), m = 0;
    for (var s = 0; s + 1 < v.spans.length; s += 2) {
      for (var k = v.spans[s]; k < v.spans[s] + v.spans[s + 1]; k++, m++) { x[k] = px[m]; y[k] = py[m]; psi[k] = pp[m]; }
    }
    var controlledIndex = D.controls.findIndex(function (c) { return c.vessel === idx; });
    var colour = idx === 0 ? EGO : (controlledIndex >= 0 ? CONTROLLED_RGB[Math.min(controlledIndex, 3)] || [90, 90, 90] : OBSTACLE_RGB);
    return { info: v, x: x, y: y, psi: psi, path_x: undelta(v.path_x, 100), path_y: undelta(v.path_y, 100), colour: colour };
  });
  var controls = D.controls.map(function (c) {
    var t = undelta(c.t_ms, 1000), px = undelta(c.pred_x, 100), py = undelta(c.pred_y, 100), start = [], acc = 0;
    for (var i = 0; i < c.pred_n.length; i++) { start.push(acc); acc += c.pred_n[i]; }
    var detail = {};
    c.status_detail.forEach(function (d) { detail[d[0]] = d[1]; });
    return { raw: c, t: t, px: px, py: py, start: start, detail: detail };
  });
  var labelT = undelta(D.labels.t_ms, 1000);
  var clearT = undelta(D.clearance.t_ms, 1000);

  // Map image: one pixel per cell, row 0 (the bottom) first; the world transform flips y.
  var mapCanvas = document.createElement('canvas');
  mapCanvas.width = D.map.width; mapCanvas.height = D.map.height;
  (function () {
    var mctx = mapCanvas.getContext('2d'), img = mctx.createImageData(D.map.width, D.map.height), p = 0;
    var colours = [WATER, QUAY, UNKNOWN];
    D.map.runs.forEach(function (r) {
      var len = Math.floor(r / 4), c = colours[r % 4] || UNKNOWN;
      for (var i = 0; i < len; i++, p++) { var o = 4 * p; img.data[o] = c[0]; img.data[o + 1] = c[1]; img.data[o + 2] = c[2]; img.data[o + 3] = 255; }
    });
    if (p !== D.map.width * D.map.height) { throw new Error('map data has ' + p + ' cells for ' + D.map.width + ' x ' + D.map.height); }
    mctx.putImageData(img, 0, 0);
  })();
  function mapToWorld(mx, my) {
    var o = D.map.origin, c = Math.cos(o[2]), s = Math.sin(o[2]);
    return [o[0] + c * mx - s * my, o[1] + s * mx + c * my];
  }
  var mapBounds = (function () {
    var w = D.map.width * D.map.resolution, h = D.map.height * D.map.resolution;
    var cs = [mapToWorld(0, 0), mapToWorld(w, 0), mapToWorld(0, h), mapToWorld(w, h)];
    return [Math.min.apply(null, cs.map(function (p) { return p[0]; })), Math.max.apply(null, cs.map(function (p) { return p[0]; })),
            Math.min.apply(null, cs.map(function (p) { return p[1]; })), Math.max.apply(null, cs.map(function (p) { return p[1]; }))];
  })();

  // Canvas sizes: fixed CSS sizes from the map's aspect (independent of the window).
  var dpr = window.devicePixelRatio || 1;
  var scene = document.getElementById('scene'), plot = document.getElementById('clearance');
  var aspect = (mapBounds[3] - mapBounds[2]) / Math.max(1e-9, mapBounds[1] - mapBounds[0]);
  var sceneW = 1200, sceneH = Math.round(Math.min(800, Math.max(240, sceneW * aspect)));
  if (sceneW * aspect > 800) { sceneW = Math.max(400, Math.round(800 / aspect)); }
  function sizeCanvas(c, w, h) { c.style.width = w + 'px'; c.style.height = h + 'px'; c.width = Math.round(w * dpr); c.height = Math.round(h * dpr); }
  sizeCanvas(scene, sceneW, sceneH);
  sizeCanvas(plot, 1200, 220);
  var ctx = scene.getContext('2d'), pctx = plot.getContext('2d');

  var slider = document.getElementById('slider'), playBtn = document.getElementById('play');
  var speedSel = document.getElementById('speed'), follow = document.getElementById('follow'), zoomSel = document.getElementById('zoom');
  var statusEl = document.getElementById('status'), timeEl = document.getElementById('time');
  slider.max = String(n - 1);
  var current = 0, playing = false, playT = 0, lastFrame = null;

  function view() {
    if (follow.checked && isFinite(vessels[0].x[current])) {
      var span = parseFloat(zoomSel.value), cx = vessels[0].x[current], cy = vessels[0].y[current];
      var hy = 0.5 * span * sceneH / sceneW;
      return [cx - 0.5 * span, cx + 0.5 * span, cy - hy, cy + hy];
    }
    return mapBounds;
  }
  function transform(b) {
    var s = Math.min(sceneW / (b[1] - b[0]), sceneH / (b[3] - b[2]));
    var ox = 0.5 * (sceneW - s * (b[1] - b[0])) - s * b[0];
    var oy = 0.5 * (sceneH + s * (b[3] - b[2])) + s * b[2];
    return [ox, oy, s];
  }

  function hullPath(x, y, psi, L, W) {
    var c = Math.cos(psi), s = Math.sin(psi);
    ctx.beginPath();
    [[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5]].forEach(function (k, i) {
      var bx = k[0] * L, by = k[1] * W, wx = x + c * bx - s * by, wy = y + s * bx + c * by;
      if (i === 0) { ctx.moveTo(wx, wy); } else { ctx.lineTo(wx, wy); }
    });
    ctx.closePath();
  }
  // Paths are built in world coordinates and stroked in CSS pixels (line widths in px).
  function worldMode(tr) { ctx.setTransform(dpr * tr[2], 0, 0, -dpr * tr[2], dpr * tr[0], dpr * tr[1]); }
  function pixelMode() { ctx.setTransform(dpr, 0, 0, dpr, 0, 0); }

  function labelAt(j, tick) {
    var codes = D.labels.codes[j];
    if (tick < 0 || !codes || tick >= codes.length || codes[tick] < 0) { return null; }
    var c = codes[tick], reasons = [];
    if (c & 8) { reasons.push('kind'); }
    if (c & 16) { reasons.push('length'); }
    if (c & 32) { reasons.push('crossing rule'); }
    return { region: REGIONS[c & 7] || '?', priority: reasons.length > 0, reasons: reasons, distance: D.labels.distance[j][tick] / 100 };
  }

  function drawScene() {
    var tr = transform(view()), t = T[current];
    pixelMode();
    ctx.fillStyle = '#fff';
    ctx.fillRect(0, 0, sceneW, sceneH);
    // Map.
    worldMode(tr);
    var o = D.map.origin;
    ctx.save();
    ctx.translate(o[0], o[1]); ctx.rotate(o[2]); ctx.scale(D.map.resolution, D.map.resolution);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(mapCanvas, 0, 0);
    ctx.restore();
    // Global paths.
    vessels.forEach(function (v) {
      if (v.path_x.length < 2) { return; }
      worldMode(tr); ctx.beginPath();
      for (var i = 0; i < v.path_x.length; i++) { if (i === 0) { ctx.moveTo(v.path_x[i], v.path_y[i]); } else { ctx.lineTo(v.path_x[i], v.path_y[i]); } }
      pixelMode(); ctx.strokeStyle = 'rgba(0,0,255,0.6)'; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]); ctx.stroke(); ctx.setLineDash([]);
    });
    // Tracks: whole run faint, the past solid.
    vessels.forEach(function (v) {
      // [last sample, share of white blended into the vessel colour, line width]
      [[n - 1, 0.8, 1], [current, 0.3, 2]].forEach(function (pass) {
        worldMode(tr); ctx.beginPath();
        var pen = false;
        for (var k = 0; k <= pass[0]; k++) {
          if (!isFinite(v.x[k])) { pen = false; continue; }
          if (!pen) { ctx.moveTo(v.x[k], v.y[k]); pen = true; } else { ctx.lineTo(v.x[k], v.y[k]); }
        }
        pixelMode(); ctx.strokeStyle = rgb(v.colour.map(function (c) { return Math.round((1 - pass[1]) * c + pass[1] * 255); })); ctx.lineWidth = pass[2]; ctx.stroke();
      });
    });
    // Predicted trajectories at the last planning tick.
    controls.forEach(function (c) {
      var i = lastAtOrBefore(c.t, t);
      if (i < 0 || c.raw.pred_n[i] < 2) { return; }
      var v = vessels[c.raw.vessel], s0 = c.start[i], m = c.raw.pred_n[i];
      worldMode(tr); ctx.beginPath();
      for (var k = 0; k < m; k++) { if (k === 0) { ctx.moveTo(c.px[s0], c.py[s0]); } else { ctx.lineTo(c.px[s0 + k], c.py[s0 + k]); } }
      pixelMode(); ctx.strokeStyle = c.raw.vessel === 0 ? 'rgb(210,0,210)' : rgb(v.colour, 0.8); ctx.lineWidth = 2; ctx.stroke();
      for (var k2 = 0; k2 < m; k2++) {
        var p = [tr[0] + tr[2] * c.px[s0 + k2], tr[1] - tr[2] * c.py[s0 + k2]];
        ctx.fillStyle = c.raw.vessel === 0 ? 'rgb(150,0,150)' : rgb(v.colour);
        ctx.fillRect(p[0] - 1.5, p[1] - 1.5, 3, 3);
      }
    });
    // Vessels: the ego last so that nothing covers it.
    var tick = lastAtOrBefore(labelT, t);
    for (var jj = vessels.length - 1; jj >= 0; jj--) {
      var v = vessels[jj], x = v.x[current], y = v.y[current], psi = v.psi[current], info = v.info;
      if (!isFinite(x)) { continue; }
      worldMode(tr);
      ctx.beginPath(); ctx.ellipse(x, y, info.ellipse[0], info.ellipse[1], psi, 0, 2 * Math.PI);
      pixelMode(); ctx.strokeStyle = jj === 0 ? 'rgb(160,80,0)' : rgb(v.colour.map(function (c) { return Math.round(0.6 * c); })); ctx.lineWidth = 1; ctx.setLineDash([4, 3]); ctx.stroke(); ctx.setLineDash([]);
      worldMode(tr); hullPath(x, y, psi, info.length, info.width);
      ctx.fillStyle = jj === 0 ? rgb(EGO) : rgb(v.colour, 0.75); ctx.fill();
      if (jj !== 0) { pixelMode(); ctx.strokeStyle = '#000'; ctx.lineWidth = 1; ctx.stroke(); }
      // Bow marker (other vessels only: the ego's fill colour must stay unmixed).
      if (jj !== 0) {
        var bx = x + 0.5 * info.length * Math.cos(psi), by = y + 0.5 * info.length * Math.sin(psi);
        ctx.fillStyle = '#000'; ctx.fillRect(tr[0] + tr[2] * bx - 1.5, tr[1] - tr[2] * by - 1.5, 3, 3);
      }
      // Label.
      pixelMode();
      var px = tr[0] + tr[2] * x, py = tr[1] - tr[2] * y, text = info.name, lab = jj === 0 ? null : labelAt(jj, tick);
      if (lab) { text += ': ' + lab.region + (lab.priority ? ', PRIORITY (' + lab.reasons.join(', ') + ')' : ', no priority'); }
      ctx.font = '12px sans-serif';
      var tw = ctx.measureText(text).width, ly = py - Math.max(10, tr[2] * 0.6 * info.length) - 6;
      ctx.fillStyle = 'rgba(255,255,255,0.8)'; ctx.fillRect(px - 2, ly - 11, tw + 4, 14);
      ctx.fillStyle = lab && lab.priority ? '#b00000' : '#111'; ctx.fillText(text, px, ly);
    }
    statusEl.setAttribute('data-transform', JSON.stringify(tr));
  }

  function drawPlot() {
    var W = 1200, H = 220, L = 50, R = 24, TOP = 22, B = 30;
    pctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    pctx.fillStyle = '#fff'; pctx.fillRect(0, 0, W, H);
    var series = [{ name: 'quay', colour: [0, 0, 0], v: D.clearance.quay }];
    D.clearance.vessels.forEach(function (vals, j) { if (j !== 0 && vals.length) { series.push({ name: vessels[j].info.name, colour: vessels[j].colour, v: vals }); } });
    var vmax = 0;
    series.forEach(function (s) { s.v.forEach(function (c) { if (c !== null) { vmax = Math.max(vmax, c / 100); } }); });
    vmax = Math.min(15, Math.max(2, Math.ceil(vmax)));
    var xs = function (t) { return L + (W - L - R) * t / Math.max(tEnd, 1e-9); };
    var ys = function (c) { return TOP + (H - TOP - B) * (1 - Math.min(c, vmax) / vmax); };
    pctx.strokeStyle = '#ddd'; pctx.lineWidth = 1; pctx.fillStyle = '#444'; pctx.font = '11px sans-serif';
    for (var g = 0; g <= vmax; g += Math.max(1, Math.round(vmax / 5))) {
      pctx.beginPath(); pctx.moveTo(L, ys(g)); pctx.lineTo(W - R, ys(g)); pctx.stroke(); pctx.fillText(g + ' m', 8, ys(g) + 4);
    }
    var step = tEnd > 100 ? 20 : (tEnd > 40 ? 10 : 5);
    for (var tt = 0; tt <= tEnd + 1e-9; tt += step) { pctx.fillText(tt + ' s', xs(tt) - 8, H - 10); }
    pctx.strokeStyle = '#c00'; pctx.beginPath(); pctx.moveTo(L, ys(0)); pctx.lineTo(W - R, ys(0)); pctx.stroke();
    series.forEach(function (s) {
      pctx.strokeStyle = rgb(s.colour); pctx.lineWidth = 1.5; pctx.beginPath();
      var pen = false;
      for (var i = 0; i < s.v.length; i++) {
        if (s.v[i] === null) { pen = false; continue; }
        var X = xs(clearT[i]), Y = ys(s.v[i] / 100);
        if (!pen) { pctx.moveTo(X, Y); pen = true; } else { pctx.lineTo(X, Y); }
      }
      pctx.stroke();
    });
    var lx = L + 10;
    series.forEach(function (s, i) {
      var min = i === 0 ? D.clearance.min_quay : D.clearance.min_vessels[D.clearance.vessels.indexOf(s.v)];
      var text = s.name + (min === null || min === undefined ? '' : ' (min ' + min.toFixed(2) + ' m)');
      pctx.fillStyle = rgb(s.colour); pctx.fillRect(lx, 8, 12, 3); pctx.fillStyle = '#222'; pctx.fillText(text, lx + 16, 14);
      lx += pctx.measureText(text).width + 40;
    });
    pctx.fillStyle = '#222'; pctx.fillText('ego clearance: footprint discs to the quay / to each vessel\'s ellipse (axis capped at ' + vmax + ' m)', lx, 14);
    pctx.strokeStyle = '#0060ff'; pctx.lineWidth = 1.5; pctx.beginPath(); pctx.moveTo(xs(T[current]), TOP); pctx.lineTo(xs(T[current]), H - B); pctx.stroke();
  }

  function esc(s) { return String(s).replace(/[&<>"]/g, function (c) { return { '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]; }); }
  function drawPanels() {
    var t = T[current], tick = lastAtOrBefore(labelT, t), ci = lastAtOrBefore(clearT, t), rows = ['<tr><th>vessel</th><th>kind</th><th>L x W [m]</th><th>situation</th><th>priority over the ego</th><th>distance</th><th>clearance</th></tr>'];
    vessels.forEach(function (v, j) {
      var info = v.info, lab = j === 0 ? null : labelAt(j, tick);
      var cl = j === 0 ? D.clearance.quay[ci] : (D.clearance.vessels[j] || [])[ci];
      rows.push('<tr><td><span class="swatch" style="background:' + rgb(v.colour) + '"></span>' + esc(info.name) + (info.method ? ' (' + esc(info.method) + ')' : '') + '</td><td>' + esc(info.kind) +
        '</td><td>' + info.length.toFixed(2) + ' x ' + info.width.toFixed(2) + '</td><td>' + (j === 0 ? 'ego' : (lab ? lab.region : 'absent')) + '</td><td>' +
        (lab ? (lab.priority ? '<span class="prio">yes: ' + lab.reasons.join(', ') + '</span>' : 'no') : '') + '</td><td>' + (lab ? lab.distance.toFixed(1) + ' m' : '') +
        '</td><td>' + (cl === null || cl === undefined ? '' : (j === 0 ? 'quay ' : '') + (cl / 100).toFixed(2) + ' m') + '</td></tr>');
    });
    document.getElementById('vessels').innerHTML = rows.join('');
    var prow = ['<tr><th>vessel</th><th>tick t</th><th>status</th><th>command source</th><th>SQP / QP iterations</th><th>slack</th><th>applied f1..f4 [N]</th></tr>'];
    controls.forEach(function (c) {
      var i = lastAtOrBefore(c.t, t);
      if (i < 0) { return; }
      var st = ['ok', 'solver failure', 'invalid state'][c.raw.status[i]] + (c.detail[i] ? ': ' + esc(c.detail[i]) : '');
      var src = c.raw.source[i] === 0 ? 'fresh plan' : (c.raw.source[i] < 0 ? 'ZERO THRUST' : 'stale plan, age ' + c.raw.source[i]);
      prow.push('<tr><td>' + esc(vessels[c.raw.vessel].info.name) + '</td><td>' + c.t[i].toFixed(1) + '</td><td>' + st + '</td><td>' + src + '</td><td>' + c.raw.sqp_it[i] + ' / ' + c.raw.qp_it[i] +
        '</td><td>' + (c.raw.slack[i] / 1000).toFixed(3) + '</td><td>' + c.raw.applied[i].map(function (f) { return (f / 100).toFixed(2); }).join(' ') + '</td></tr>');
    });
    document.getElementById('planner').innerHTML = prow.join('');
  }

  function render() {
    drawScene();
    drawPlot();
    drawPanels();
    slider.value = String(current);
    timeEl.textContent = 't = ' + T[current].toFixed(2) + ' s';
    var r = scene.getBoundingClientRect();
    statusEl.setAttribute('data-canvas', JSON.stringify([r.left + window.scrollX + scene.clientLeft, r.top + window.scrollY + scene.clientTop, sceneW, sceneH]));
    statusEl.setAttribute('data-t', T[current].toFixed(3));
    if (window.__replayErrors.length === 0) {
      statusEl.setAttribute('data-state', 'ok');
      statusEl.textContent = 'sample ' + current + ' of ' + (n - 1);
      document.title = 'REPLAY-OK t=' + T[current].toFixed(3) + ' ' + D.title;
    }
  }

  function seekTime(t) {
    var k = lastAtOrBefore(T, t);
    if (k < n - 1 && k >= 0 && Math.abs(T[k + 1] - t) < Math.abs(T[k] - t)) { k += 1; }
    current = Math.max(0, k);
    render();
  }
  function fromHash() {
    var m = /(?:^|[#&])t=([0-9.eE+-]+)/.exec(window.location.hash);
    if (/(?:^|[#&])follow=1/.test(window.location.hash)) { follow.checked = true; }
    seekTime(m ? parseFloat(m[1]) : 0);
    if (/(?:^|[#&])play=1/.test(window.location.hash) && !playing) { setPlaying(true); }
  }
  function setPlaying(p) {
    playing = p;
    playBtn.innerHTML = playing ? '&#10074;&#10074; pause' : '&#9654; play';
    if (playing) {
      if (current >= n - 1) { current = 0; }
      playT = T[current]; lastFrame = null;
      frame();
    }
  }
  // Timer-driven (25 frames/s) rather than requestAnimationFrame: headless browsers with a
  // virtual time budget run timers but may never produce animation frames.
  function frame() {
    if (!playing) { return; }
    var now = performance.now();
    if (lastFrame !== null) { playT += (now - lastFrame) / 1000 * parseFloat(speedSel.value); }
    lastFrame = now;
    if (playT >= tEnd) { playT = tEnd; seekTime(playT); setPlaying(false); return; }
    seekTime(playT);
    window.setTimeout(frame, 40);
  }

  playBtn.addEventListener('click', function () { setPlaying(!playing); });
  slider.addEventListener('input', function () { current = parseInt(slider.value, 10); playT = T[current]; render(); });
  follow.addEventListener('change', render);
  zoomSel.addEventListener('change', render);
  plot.addEventListener('click', function (e) {
    var r = plot.getBoundingClientRect(), t = (e.clientX - r.left - 50) / (1200 - 50 - 24) * tEnd;
    seekTime(Math.max(0, Math.min(tEnd, t))); playT = T[current];
  });
  document.addEventListener('keydown', function (e) {
    if (e.target && e.target.tagName === 'SELECT') { return; }
    if (e.key === ' ') { e.preventDefault(); setPlaying(!playing); }
    if (e.key === 'ArrowRight') { current = Math.min(n - 1, current + 1); render(); }
    if (e.key === 'ArrowLeft') { current = Math.max(0, current - 1); render(); }
  });
  window.addEventListener('hashchange', fromHash);

  var ego = D.vessels[0], goal = ego.reached_at === null ? 'goal not reached' : 'goal reached at ' + ego.reached_at.toFixed(1) + ' s';
  document.getElementById('summary').textContent = 'seed ' + D.seed + ', map ' + D.map_source + ', ' + tEnd.toFixed(1) + ' s simulated, ' + goal + (ego.diverged ? ', DIVERGED' : '');
  document.getElementById('legend').innerHTML = '<h2>Legend</h2>' +
    '<div><span class="swatch" style="background:' + rgb(EGO) + '"></span>ego footprint; dashed: ellipses (a = L/&radic;2, b = W/&radic;2)</div>' +
    '<div><span class="swatch" style="background:rgb(210,0,210)"></span>ego predicted trajectory at the last planning tick</div>' +
    '<div><span class="swatch" style="background:rgba(0,0,255,0.6)"></span>global path (dashed)</div>' +
    '<div>labels: the ego\'s view at its last planning tick (situation.rs, from the recorded poses); ' +
    'PRIORITY = the ego gives way (lmpcc ignores it)</div>';
  fromHash();
})();
