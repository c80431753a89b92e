// flatplay view: sort a data table (compare metrics, sweep.csv) by a column with its header button.
(function () {
  "use strict";
  Array.prototype.forEach.call(document.querySelectorAll("table.sortable"), function (table) {
    var tbody = table.tBodies[0];
    var rows = Array.prototype.slice.call(tbody.rows);
    rows.forEach(function (r, i) { r.setAttribute("data-order", String(i)); });
    Array.prototype.forEach.call(table.querySelectorAll("thead button.sort"), function (b) {
      b.addEventListener("click", function () {
        var col = parseInt(b.getAttribute("data-col"), 10), th = b.parentNode;
        var desc = th.getAttribute("aria-sort") === "ascending";
        Array.prototype.forEach.call(table.querySelectorAll("thead th"), function (h) { h.removeAttribute("aria-sort"); });
        th.setAttribute("aria-sort", desc ? "descending" : "ascending");
        function key(r) {
          var c = r.cells[col];
          if (!c) { return null; }
          var v = c.getAttribute("data-v");
          return v !== null ? parseFloat(v) : c.textContent;
        }
        rows.sort(function (x, y) {
          var a = key(x), b2 = key(y), c;
          if (typeof a === "number" && typeof b2 === "number") { c = a - b2; }
          else { c = String(a).localeCompare(String(b2), undefined, {numeric: true}); }
          return (desc ? -c : c) || (+x.getAttribute("data-order") - +y.getAttribute("data-order"));
        });
        rows.forEach(function (r) { tbody.appendChild(r); });
      });
    });
  });
  document.body.setAttribute("data-ready", "1");
}());
