"""The HTML of a viewer site: the grid of runs, a run page, a compare page and a group page.

Pages are plain HTML that works from the file system (every link and asset relative, data inline as
JSON, no fetches); the scripts in ``static/`` add sorting, filtering and the step slider. Everything
interactive is a real link, button, select, input or range slider with a label, so the pages work by
keyboard.
"""

from __future__ import annotations

import json
from html import escape
from typing import Any


def fmt(value: Any) -> str:
    """A value as shown in a page: floats to 4 significant digits, None as a dash."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def json_script(element_id: str, data: Any) -> str:
    """Data for a page's script, inline (a file:// page cannot fetch JSON)."""
    text = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    return f'<script id="{element_id}" type="application/json">{text}</script>'


def page(title: str, body: str, root: str, scripts: tuple[str, ...] = (), data: str = "") -> str:
    """A whole page; ``root`` is the relative path from the page to the site root ("" or "../../")."""
    tags = "".join(f'<script src="{root}assets/{escape(s)}"></script>' for s in scripts)
    return ("<!DOCTYPE html>\n"
            '<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{escape(title)}</title>"
            f'<link rel="stylesheet" href="{root}assets/viewer.css"></head>'
            '<body><a class="skip" href="#main">Skip to content</a>'
            f'<main id="main">{body}</main>{data}{tags}</body></html>\n')


def _breakable(label: str) -> str:
    """A run label that may wrap after each "/" (long sweep paths)."""
    return "/<wbr>".join(escape(part) for part in label.split("/"))


def _dl(items: list[tuple[str, Any]], cls: str = "facts") -> str:
    rows = "".join(f"<div><dt>{escape(k)}</dt><dd>{escape(fmt(v))}</dd></div>" for k, v in items)
    return f'<dl class="{cls}">{rows}</dl>'


def _img(src: str | None, alt: str, cls: str = "", lazy: bool = True, size: tuple[int, int] | None = None) -> str:
    if not src:
        return f'<div class="noimg {cls}" role="img" aria-label="{escape(alt)}: not available">–</div>'
    dims = f' width="{size[0]}" height="{size[1]}"' if size else ""
    loading = ' loading="lazy" decoding="async"' if lazy else ""
    return f'<img class="{cls}" src="{escape(src)}" alt="{escape(alt)}"{dims}{loading}>'


# --- index ------------------------------------------------------------------------------------------
def card(run: dict[str, Any]) -> str:
    f = run["fields"]
    name = f["name"]
    facts = [("top class", f.get("top_class")), ("top prob", f.get("top_prob")),
             ("reward", f.get("reward")), ("steps", f.get("steps"))]
    if run.get("judge") is not None:
        facts.insert(2, ("judge", run["judge"]))
    if f.get("setting") is not None:
        facts.append(("setting", f["setting"]))
    if f.get("seed") is not None and f.get("group") is not None:
        facts.append(("seed", f["seed"]))
    if f.get("status") != "finished":
        facts.append(("status", f.get("status")))
    if run.get("problems"):
        n = len(run["problems"])
        facts.append(("unreadable", f"{n} file{'s' if n != 1 else ''} (see the run page)"))
    look = " pixelated" if run.get("pixelated") else ""
    thumbs = (_img(run.get("final"), f"final state of {name}", "final" + look, size=run.get("thumb"))
              + _img(run.get("animation"), f"animation of {name}", "anim" + look, size=run.get("thumb")))
    return (f'<li class="card" data-id="{escape(run["id"])}">'
            f'<h2><a href="{escape(run["href"])}">{_breakable(name)}</a></h2>'
            f'<div class="thumbs">{thumbs}</div>{_dl(facts)}</li>')


def index_page(title: str, runs: list[dict[str, Any]], fields: list[dict[str, Any]],
               groups: list[dict[str, Any]], compares: list[dict[str, Any]]) -> str:
    options = "".join(f'<option value="{escape(x["key"])}">{escape(x["key"])}</option>' for x in fields)
    parts = [f"<h1>{escape(title)}</h1>",
             f'<p class="sub">{len(runs)} run{"s" if len(runs) != 1 else ""}'
             + (f', {len(groups)} group{"s" if len(groups) != 1 else ""}' if groups else "")
             + (f', {len(compares)} comparison{"s" if len(compares) != 1 else ""}' if compares else "")
             + "</p>"]
    if compares or groups:
        items = [f'<li><a href="{escape(c["href"])}">comparison {escape(c["label"])}</a></li>' for c in compares]
        for g in groups:
            items.append(f'<li><a href="{escape(g["href"])}">{escape(g["kind"])} {escape(g["label"])}</a> '
                         f'({len(g["runs"])} runs) <button type="button" class="only-group" '
                         f'data-group="{escape(g["label"])}">show only these runs</button></li>')
        parts.append(f'<nav aria-label="comparisons and groups"><ul class="links">{"".join(items)}</ul></nav>')
    if runs:
        parts.append(
            '<section class="controls" aria-label="sort and filter the runs">'
            '<div><label for="sort-key">Sort by</label> '
            f'<select id="sort-key"><option value="">(as found)</option>{options}</select> '
            '<button type="button" id="sort-dir" aria-pressed="false">ascending</button></div>'
            '<div><label for="filter-key">Filter on</label> '
            f'<select id="filter-key"><option value="">any field</option>{options}</select> '
            '<label for="filter-value">value</label> '
            '<input id="filter-value" type="search" autocomplete="off" '
            'placeholder="text, =7, &gt;0.5, &lt;=10, !=x" aria-describedby="filter-help"> '
            '<button type="button" id="filter-clear">Clear</button>'
            '<span id="filter-help" class="help">text: part of a value; =, !=, &lt;, &lt;=, &gt;, &gt;=: '
            'whole values</span></div>'
            '<p id="count" role="status" aria-live="polite"></p></section>')
        parts.append(f'<ul id="grid" class="grid">{"".join(card(r) for r in runs)}</ul>')
    data = {"fields": fields, "runs": [{"id": r["id"], "f": r["fields"]} for r in runs]}
    return page(title, "".join(parts), "", ("grid.js",), json_script("runs-data", data))


# --- run page ---------------------------------------------------------------------------------------
STEP_KEYS = ("reward", "entropy", "top_class", "top_prob", "rair", "closeness_reached", "valid",
             "evaluations", "unique_evaluations", "evals_per_s", "seconds", "action")


def run_page(run: dict[str, Any], prev: dict[str, Any] | None, nxt: dict[str, Any] | None) -> str:
    f = run["fields"]
    name = f["name"]
    nav = ['<a href="../../index.html">all runs</a>']
    for other, rel, word in ((prev, "prev", "previous"), (nxt, "next", "next")):
        if other:
            nav.append(f'<a href="../{escape(other["id"])}/index.html" rel="{rel}">'
                       f'{word}: {escape(other["fields"]["name"])}</a>')
    facts = [(k, f.get(k)) for k in ("status", "env", "group", "setting", "seed", "steps", "reward", "top_class",
                                     "top_prob", "entropy", "rair", "evaluations", "unique_evaluations",
                                     "evals_per_s", "seconds") if f.get(k) is not None]
    if run.get("judge") is not None:
        facts.insert(0, ("judge", run["judge"]))
    facts += [(k, v) for k, v in f.items() if (k.startswith("terms.") or k.startswith("config.")) and v is not None]
    steps = run["steps"]
    n_steps = run["n_steps"]
    frames = run.get("frames")
    body = [f'<nav aria-label="runs" class="crumbs">{" · ".join(nav)}</nav>', f"<h1>{escape(name)}</h1>"]
    if run.get("problems"):
        items = "".join(f"<li>{escape(p)}</li>" for p in run["problems"])
        body.append(f'<section class="problems" role="alert"><h2>Could not be read</h2><ul>{items}</ul></section>')
    body.append(_dl(facts))
    if n_steps is not None:
        player = ['<section aria-labelledby="steps-h" class="player"><h2 id="steps-h">Steps</h2><div class="row">']
        if frames:
            player.append('<div id="frame" class="frame" role="img" aria-label="state at step 0"></div>')
        else:
            player.append(f'<p class="note">{escape(run.get("frames_note") or "no per-step images")}</p>')
        player.append(
            '<div class="stepper">'
            f'<label for="step">Step <output id="step-out" for="step">{n_steps}</output> of {n_steps}</label>'
            f'<input type="range" id="step" min="0" max="{n_steps}" step="1" value="{n_steps}" '
            f'aria-valuetext="step {n_steps}">'
            '<div class="buttons">'
            '<button type="button" id="first" aria-label="first step">|&lt;</button>'
            '<button type="button" id="prev" aria-label="previous step">&lt;</button>'
            '<button type="button" id="play" aria-pressed="false">play</button>'
            '<button type="button" id="next" aria-label="next step">&gt;</button>'
            '<button type="button" id="last" aria-label="last step">&gt;|</button></div>'
            '<table id="terms" class="terms"><caption>numbers of this step</caption><tbody></tbody></table>'
            "</div></div>")
        player.append("</section>")
        body += player
    media = []
    if run.get("animation"):
        media.append('<figure><figcaption>animation</figcaption>'
                     + _img(run["animation"], f"animation of {name}", "anim big", lazy=False) + "</figure>")
    if run.get("final"):
        media.append('<figure><figcaption>final state</figcaption>'
                     + _img(run["final"], f"final state of {name}", "final big", lazy=False) + "</figure>")
    if media:
        body.append(f'<section aria-label="images" class="media">{"".join(media)}</section>')
    if run.get("rewards"):
        body.append('<section aria-labelledby="rewards-h"><h2 id="rewards-h">Rewards</h2>'
                    + _img(run["rewards"], f"reward terms over the env steps of {name}", "plot", lazy=False)
                    + "</section>")
    body.append('<section aria-labelledby="config-h"><h2 id="config-h">Config</h2>'
                f'<pre class="config" tabindex="0">{escape(run["config_text"])}</pre></section>')
    data = {"steps": steps, "n_steps": n_steps, "frames": frames, "keys": list(STEP_KEYS)}
    return page(name, "".join(body), "../../", ("run.js",), json_script("steps-data", data))


# --- compare and group pages -----------------------------------------------------------------------
def table(rows: list[dict[str, Any]], caption: str, table_id: str) -> str:
    if not rows:
        return f"<p>{escape(caption)}: no rows</p>"
    cols: list[str] = []
    for r in rows:
        cols += [c for c in r if c not in cols]
    head = "".join(f'<th scope="col"><button type="button" class="sort" data-col="{i}">{escape(c)}</button></th>'
                   for i, c in enumerate(cols))
    body = []
    for r in rows:
        cells = []
        for i, c in enumerate(cols):
            v = r.get(c)
            sort = f' data-v="{escape(str(v))}"' if isinstance(v, (int, float)) and not isinstance(v, bool) else ""
            tag = "th scope=\"row\"" if i == 0 else "td"
            cells.append(f"<{tag}{sort}>{escape(fmt(v))}</{tag.split()[0]}>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<div class="scroll" tabindex="0" role="region" aria-label="{escape(caption)}">'
            f'<table id="{escape(table_id)}" class="data sortable"><caption>{escape(caption)}</caption>'
            f'<thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table></div>')


def files_page(kind: str, label: str, tables: list[tuple[str, list[dict[str, Any]]]],
               images: list[str], text: str | None, runs: list[dict[str, Any]] | None = None) -> str:
    """A compare output or a group (seeds folder / sweep): its tables, plots, text and runs."""
    body = ['<nav aria-label="site" class="crumbs"><a href="../../index.html">all runs</a></nav>',
            f"<h1>{escape(kind)} {escape(label)}</h1>"]
    for k, (caption, rows) in enumerate(tables):
        body.append(table(rows, caption, f"table-{k}"))
    for img in images:
        body.append(f'<figure><figcaption>{escape(img)}</figcaption>'
                    + _img(img, f"{img} of {kind} {label}", "plot", lazy=False) + "</figure>")
    if runs:
        items = "".join(f'<li><a href="../../{escape(r["href"])}">{escape(r["fields"]["name"])}</a></li>' for r in runs)
        body.append(f'<section aria-labelledby="runs-h"><h2 id="runs-h">Runs</h2><ul>{items}</ul></section>')
    if text:
        body.append(f'<details><summary>report.md</summary><pre tabindex="0">{escape(text)}</pre></details>')
    return page(f"{kind} {label}", "".join(body), "../../", ("table.js",))
