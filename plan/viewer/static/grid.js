// flatplay view: sort and filter the grid of runs (index.html). Data: #runs-data (inline JSON).
// The state lives in the address's #hash (sort=KEY&dir=desc&fkey=KEY&f=VALUE) so a view can be linked.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("runs-data").textContent);
  var grid = document.getElementById("grid");
  if (!grid) { document.body.setAttribute("data-ready", "1"); return; }
  var numeric = {};
  data.fields.forEach(function (f) { numeric[f.key] = f.numeric; });
  var byId = {};
  data.runs.forEach(function (r, i) { r.order = i; byId[r.id] = r; });
  var cards = Array.prototype.slice.call(grid.children);
  var sortKey = document.getElementById("sort-key");
  var sortDir = document.getElementById("sort-dir");
  var filterKey = document.getElementById("filter-key");
  var filterValue = document.getElementById("filter-value");
  var count = document.getElementById("count");

  function text(v) { return v === null || v === undefined ? "" : String(v); }

  function cmp(a, b, key) {
    var va = a.f[key], vb = b.f[key];
    var ma = va === null || va === undefined, mb = vb === null || vb === undefined;
    if (ma || mb) { return ma === mb ? a.order - b.order : (ma ? 1 : -1); }  // missing values last
    var c = numeric[key] ? va - vb : text(va).localeCompare(text(vb), undefined, {numeric: true});
    return c || a.order - b.order;
  }

  // "text": part of a value; "=x", "!=x", "<x", "<=x", ">x", ">=x": whole values, numbers as numbers
  function parse(expr) {
    var m = /^\s*(<=|>=|!=|=|<|>)?\s*(.*?)\s*$/.exec(expr);
    return {op: m[1] || "~", value: m[2]};
  }

  function test(v, q) {
    if (q.value === "" && q.op === "~") { return true; }
    var s = text(v).toLowerCase(), want = q.value.toLowerCase();
    if (q.op === "~") { return s.indexOf(want) >= 0; }
    var a = parseFloat(s), b = parseFloat(want);
    var nums = s !== "" && want !== "" && isFinite(a) && isFinite(b) && String(a) !== "NaN";
    if (q.op === "=") { return nums ? a === b : s === want; }
    if (q.op === "!=") { return nums ? a !== b : s !== want; }
    if (!nums) { return false; }
    if (q.op === "<") { return a < b; }
    if (q.op === "<=") { return a <= b; }
    if (q.op === ">") { return a > b; }
    return a >= b;
  }

  function matches(run, key, q) {
    if (key) { return test(run.f[key], q); }
    for (var k in run.f) { if (Object.prototype.hasOwnProperty.call(run.f, k) && test(run.f[k], q)) { return true; } }
    return false;
  }

  function apply(save) {
    var key = sortKey.value, desc = sortDir.getAttribute("aria-pressed") === "true";
    var runs = data.runs.slice();
    if (key) { runs.sort(function (a, b) { return desc ? cmp(b, a, key) : cmp(a, b, key); }); }
    else { runs.sort(function (a, b) { return desc ? b.order - a.order : a.order - b.order; }); }
    var q = parse(filterValue.value), fkey = filterKey.value, shown = 0;
    var frag = document.createDocumentFragment();
    var cardOf = {};
    cards.forEach(function (c) { cardOf[c.getAttribute("data-id")] = c; });
    runs.forEach(function (r) {
      var c = cardOf[r.id];
      var ok = matches(r, fkey, q);
      c.hidden = !ok;
      if (ok) { shown += 1; }
      frag.appendChild(c);
    });
    grid.appendChild(frag);
    count.textContent = "showing " + shown + " of " + data.runs.length + " runs";
    if (save) {
      var h = [];
      if (key) { h.push("sort=" + encodeURIComponent(key)); }
      if (desc) { h.push("dir=desc"); }
      if (fkey) { h.push("fkey=" + encodeURIComponent(fkey)); }
      if (filterValue.value) { h.push("f=" + encodeURIComponent(filterValue.value)); }
      if (history.replaceState) { history.replaceState(null, "", h.length ? "#" + h.join("&") : location.pathname); }
    }
  }

  function setDir(desc) {
    sortDir.setAttribute("aria-pressed", desc ? "true" : "false");
    sortDir.textContent = desc ? "descending" : "ascending";
  }

  function restore() {
    var h = {};
    location.hash.replace(/^#/, "").split("&").forEach(function (p) {
      var i = p.indexOf("=");
      if (i > 0) { h[p.slice(0, i)] = decodeURIComponent(p.slice(i + 1)); }
    });
    if (h.sort && numeric.hasOwnProperty(h.sort)) { sortKey.value = h.sort; }
    setDir(h.dir === "desc");
    if (h.fkey && numeric.hasOwnProperty(h.fkey)) { filterKey.value = h.fkey; }
    if (h.f) { filterValue.value = h.f; }
  }

  sortKey.addEventListener("change", function () { apply(true); });
  sortDir.addEventListener("click", function () {
    setDir(sortDir.getAttribute("aria-pressed") !== "true");
    apply(true);
  });
  filterKey.addEventListener("change", function () { apply(true); });
  filterValue.addEventListener("input", function () { apply(true); });
  document.getElementById("filter-clear").addEventListener("click", function () {
    filterKey.value = ""; filterValue.value = ""; apply(true); filterValue.focus();
  });
  Array.prototype.forEach.call(document.querySelectorAll("button.only-group"), function (b) {
    b.addEventListener("click", function () {
      filterKey.value = "group"; filterValue.value = "=" + b.getAttribute("data-group"); apply(true);
      grid.scrollIntoView();
    });
  });
  restore();
  apply(false);
  document.body.setAttribute("data-ready-ms", String(Math.round(performance.now())));
  document.body.setAttribute("data-ready", "1");
}());
