// flatplay view: the step slider of a run page. Data: #steps-data (inline JSON):
// {steps: [record of step 1, 2, ...], n_steps, frames: {file, cols, rows, tile: [w, h], steps: [...]}, keys}
(function () {
  "use strict";
  var d = JSON.parse(document.getElementById("steps-data").textContent);
  var slider = document.getElementById("step");
  if (!slider) { document.body.setAttribute("data-ready", "1"); return; }
  var out = document.getElementById("step-out");
  var frame = document.getElementById("frame");
  var tbody = document.querySelector("#terms tbody");
  var playButton = document.getElementById("play");
  var byStep = {};
  d.steps.forEach(function (r) { byStep[r.step] = r; });
  var SIZE = 280;  // displayed frame height in CSS pixels
  var timer = null;

  // numbers as the pages' Python side writes them ("%.4g"): 4 significant digits, no trailing zeros
  function g4(v) {
    if (!isFinite(v)) { return String(v); }
    if (v === 0) { return "0"; }
    var s = v.toPrecision(4), e = Math.floor(Math.log10(Math.abs(Number(s))));
    if (e < -4 || e >= 4) {
      var m = Number(s).toExponential(3).split("e"), x = parseInt(m[1], 10);
      return m[0].replace(/\.?0+$/, "") + "e" + (x < 0 ? "-" : "+") + (Math.abs(x) < 10 ? "0" : "") + Math.abs(x);
    }
    return s.indexOf(".") >= 0 ? s.replace(/\.?0+$/, "") : s;
  }

  function fmt(v) {
    if (v === null || v === undefined) { return "–"; }
    if (typeof v === "boolean") { return v ? "yes" : "no"; }
    if (typeof v === "number") { return Number.isInteger(v) ? String(v) : g4(v); }
    if (Array.isArray(v)) { return "[" + v.map(fmt).join(", ") + "]"; }
    return String(v);
  }

  // the drawn state at or before step k (a long run's sheet holds only some of its states)
  function tileOf(k) {
    var s = d.frames.steps, lo = 0, hi = s.length - 1;
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (s[mid] <= k) { lo = mid; } else { hi = mid - 1; } }
    return lo;
  }

  function rows(r) {
    if (!r) { return [["", "initial state (step 0): no step record"]]; }
    // the total, then each reward term and its weight, then the other numbers in d.keys order
    var out = [], seen = {step: 1};
    function add(k) { if (!seen[k] && k in r) { out.push([k, r[k]]); seen[k] = 1; } }
    var names = Object.keys(r);
    add("reward");
    names.forEach(function (k) { if (k.indexOf("terms.") === 0) { add(k); add("weights." + k.slice(6)); } });
    d.keys.forEach(add);
    names.forEach(add);
    return out;
  }

  function show(k) {
    k = Math.max(0, Math.min(d.n_steps, k | 0));
    slider.value = k;
    out.textContent = k;
    var r = byStep[k];
    var label = "step " + k + (r && r.top_class !== undefined ? ": top class " + r.top_class + " (" + fmt(r.top_prob) + ")" : "");
    slider.setAttribute("aria-valuetext", label);
    if (frame && d.frames) {
      var f = d.frames, t = tileOf(k), col = t % f.cols, row = Math.floor(t / f.cols);
      var w = SIZE * f.tile[0] / f.tile[1], h = SIZE;
      frame.style.width = w + "px";
      frame.style.height = h + "px";
      frame.style.backgroundImage = "url(" + f.file + ")";
      frame.style.backgroundSize = (f.cols * w) + "px " + (f.rows * h) + "px";
      frame.style.backgroundPosition = (-col * w) + "px " + (-row * h) + "px";
      frame.setAttribute("data-step", String(f.steps[t]));
      frame.setAttribute("aria-label", "state at " + (f.steps[t] === k ? "step " + k : "step " + f.steps[t] + " (nearest drawn to step " + k + ")"));
    }
    var html = document.createDocumentFragment();
    rows(r).forEach(function (kv) {
      var tr = document.createElement("tr"), th = document.createElement("th"), td = document.createElement("td");
      th.scope = "row"; th.textContent = kv[0]; td.textContent = fmt(kv[1]);
      td.setAttribute("data-key", kv[0]);
      tr.appendChild(th); tr.appendChild(td); html.appendChild(tr);
    });
    tbody.textContent = "";
    tbody.appendChild(html);
  }

  function stop() {
    if (timer !== null) { clearInterval(timer); timer = null; }
    playButton.setAttribute("aria-pressed", "false");
    playButton.textContent = "play";
  }

  slider.addEventListener("input", function () { show(parseInt(slider.value, 10)); });
  document.getElementById("first").addEventListener("click", function () { stop(); show(0); });
  document.getElementById("prev").addEventListener("click", function () { stop(); show(parseInt(slider.value, 10) - 1); });
  document.getElementById("next").addEventListener("click", function () { stop(); show(parseInt(slider.value, 10) + 1); });
  document.getElementById("last").addEventListener("click", function () { stop(); show(d.n_steps); });
  playButton.addEventListener("click", function () {
    if (timer !== null) { stop(); return; }
    if (parseInt(slider.value, 10) >= d.n_steps) { show(0); }
    playButton.setAttribute("aria-pressed", "true");
    playButton.textContent = "pause";
    timer = setInterval(function () {
      var k = parseInt(slider.value, 10) + 1;
      if (k > d.n_steps) { stop(); return; }
      show(k);
    }, 100);
  });
  show(parseInt(slider.value, 10));
  document.body.setAttribute("data-ready", "1");
}());
