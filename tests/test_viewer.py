"""``flatplay view``: the static site over real tiny runs, checked as files and in headless Chromium.

The fixture runs real free play (a random compact flatnet, the default ShapeGridWorld, a tiny iCEM):
one run, a ``--seeds`` folder, a sweep (``<setting>/seed_<k>/`` with ``sweep.csv``) and a real
``flatplay compare`` output. The browser tests drive Debian's Chromium through Selenium and
chromedriver (no browser download): the grid shows every run, sorting and filtering change what is
shown, the step slider changes the image and the numbers, the pages work by keyboard, no console
errors. Screenshots go to the test's temp folder. Without Chromium the browser tests fail when CI is
set and are skipped (with the reason) otherwise.

Run as a script it measures the load time of a site of N runs in the browser::

    .venv/bin/python tests/test_viewer.py --bench 100 [--keep DIR]
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from flatplay.cli import main as flatplay_main

TINY_PLANNER = {"horizon": 3, "n_trajectories": 12, "elites_size": 3, "n_inner_iterations": 2}
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1280,1000")


def plan_config(path: Path, scorer: Path, max_steps: int, regularity: float = 0.5) -> Path:
    cfg = {"env": {"name": "shapegrid", "params": {}},
           "reward": {"semantics": {"weight": 1.0, "scorer": str(scorer)},
                      "regularity": {"weight": regularity, "params": {"precision": 1, "normalize": True}}},
           "planner": dict(TINY_PLANNER), "run": {"max_steps": max_steps, "seed": 0}}
    path.write_text(yaml.safe_dump(cfg))
    return path


def plan(*args: str) -> None:
    from plan.cli import main

    assert main(list(args)) == 0


def make_runs(root: Path, tmp: Path) -> dict:
    """Real tiny runs under ``root``: single/, seeds/ (3 seeds), sweep/ (2 settings x 2 seeds), compare/."""
    from helpers_clip import make_tiny_flatnet_export

    scorer = make_tiny_flatnet_export(tmp / "flatnet.safetensors")
    other = make_tiny_flatnet_export(tmp / "flatnet_b.safetensors", seed=1)
    cfg = plan_config(tmp / "cfg.yaml", scorer, max_steps=8)
    plan("--config", str(cfg), "--out", str(root / "single"))
    plan("--config", str(cfg), "--out", str(root / "seeds"), "--seeds", "0-2", "--run.max_steps", "5")
    rows = ["setting,seed,reward.regularity.weight"]
    for setting, weight in (("rair-0.25", 0.25), ("rair-1.0", 1.0)):
        for seed in (0, 1):
            plan("--config", str(cfg), "--out", str(root / "sweep" / setting / f"seed_{seed}"),
                 "--run.seed", str(seed), "--run.max_steps", "4", "--reward.regularity.weight", str(weight))
            rows.append(f"{setting},{seed},{weight}")
    (root / "sweep" / "sweep.csv").write_text("\n".join(rows) + "\n")
    # the judge's verdict that flatplay.judges adds to summary.json (issue 12), here by hand
    summary = json.loads((root / "single" / "summary.json").read_text())
    summary["judge"] = {"category": "7", "score": 0.81, "recognized": True, "agreed": False}
    (root / "single" / "summary.json").write_text(json.dumps(summary))
    assert flatplay_main(["compare", str(scorer), str(other), "--samples.n_random", "16", "--samples.n_true", "8",
                          "--samples.n_rollouts", "2", "--samples.rollout_steps", "5", "--bootstrap.n", "50",
                          "--progress", "false", "--out", str(root / "compare")]) == 0
    return {"n_runs": 8, "scorer": scorer}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("viewer_runs")
    info = make_runs(root / "results", tmp_path_factory.mktemp("viewer_models"))
    return {"root": root / "results", **info}


@pytest.fixture(scope="module")
def site(runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("viewer_site") / "site"
    assert flatplay_main(["view", str(runs["root"]), "--out", str(out)]) == 0
    return out


def summaries(root: Path) -> dict[str, dict]:
    """label (as the site names runs) -> summary.json of every run under root."""
    out = {}
    for p in sorted(root.rglob("summary.json")):
        out[f"{root.name}/{p.parent.relative_to(root).as_posix()}"] = json.loads(p.read_text())
    return out


# --- the files -------------------------------------------------------------------------------------
def test_site_holds_every_run_and_only_relative_paths(runs, site, tmp_path):
    index = (site / "index.html").read_text()
    data = json.loads(re.search(r'<script id="runs-data" type="application/json">(.*?)</script>', index, re.S)
                      .group(1).replace("<\\/", "</"))
    labels = [r["f"]["name"] for r in data["runs"]]
    assert sorted(labels) == sorted(summaries(runs["root"]))
    by = {r["f"]["name"]: r["f"] for r in data["runs"]}
    assert by["results/sweep/rair-1.0/seed_1"]["setting"] == "rair-1.0"
    assert by["results/sweep/rair-1.0/seed_1"]["seed"] == 1
    assert by["results/sweep/rair-1.0/seed_1"]["config.reward.regularity.weight"] == 1.0
    assert by["results/seeds/seed_2"]["group"] == "results/seeds"
    assert by["results/single"]["judge.score"] == 0.81 and by["results/single"]["judge.recognized"] is True
    assert "7 (0.81), recognized, not agreed" in index
    for label, summary in summaries(runs["root"]).items():
        assert by[label]["reward"] == summary["reward"] and by[label]["steps"] == summary["steps"]
    keys = [f["key"] for f in data["fields"]]
    assert {"reward", "top_class", "top_prob", "steps", "setting", "terms.semantics"} <= set(keys)
    # per-step frames: one tile per state of trajectory.npz, the last one equal to final.png
    import imageio.v2 as imageio

    run_dir = runs["root"] / "single"
    with np.load(run_dir / "trajectory.npz") as d:
        states = d["states"]
    page = (site / "runs" / "results-single" / "index.html").read_text()
    steps_data = json.loads(re.search(r'id="steps-data" type="application/json">(.*?)</script>', page, re.S)
                            .group(1).replace("<\\/", "</"))
    frames = steps_data["frames"]
    assert frames["steps"] == list(range(len(states))) and steps_data["n_steps"] == len(states) - 1
    sheet = imageio.imread(site / "runs" / "results-single" / frames["file"])
    w, h = frames["tile"]
    assert sheet.shape[:2] == (frames["rows"] * h, frames["cols"] * w)
    last = (len(states) - 1) // frames["cols"], (len(states) - 1) % frames["cols"]
    final = imageio.imread(run_dir / "final.png")[..., :3]
    np.testing.assert_array_equal(sheet[last[0] * h:(last[0] + 1) * h, last[1] * w:(last[1] + 1) * w], final)
    assert [r["step"] for r in steps_data["steps"]] == list(range(1, len(states)))
    # no absolute path of this machine anywhere, and every link/asset resolves inside the site
    secrets = {str(runs["root"].parent), str(runs["scorer"].parent), str(Path.cwd()), str(Path.home())}
    for f in site.rglob("*"):
        if f.suffix in (".html", ".js", ".css", ".json") or f.name == ".flatplay-view":
            text = f.read_text()
            for s in secrets:
                assert s not in text, (f, s)
            for ref in re.findall(r'(?:href|src)="([^"#?]+)', text):
                assert not ref.startswith(("/", "http:", "https:", "file:")), (f, ref)
                assert (f.parent / ref).exists(), (f, ref)
    assert "flatnet.safetensors" in page  # the scorer path is shortened, not dropped
    copied = tmp_path / "elsewhere"
    shutil.copytree(site, copied)
    assert (copied / "index.html").read_text() == index


def test_bad_input_is_one_line_and_exit_2(runs, tmp_path, capsys):
    empty = tmp_path / "empty"
    (empty / "sub").mkdir(parents=True)
    cases = [([str(empty), "--out", str(tmp_path / "s1")], "holds no runs"),
             ([str(tmp_path / "missing"), "--out", str(tmp_path / "s2")], "no such folder"),
             ([str(runs["root"] / "single" / "config.yaml"), "--out", str(tmp_path / "s3")], "is a file"),
             ([], "at least one DIR")]
    (tmp_path / "afile").write_text("x")
    cases.append(([str(runs["root"] / "single"), "--out", str(tmp_path / "afile")], "is a file"))
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    cases.append(([str(runs["root"] / "single"), "--out", str(tmp_path / "busy")], "holds other files"))
    for args, message in cases:
        capsys.readouterr()
        assert flatplay_main(["view", *args]) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err, (args, err)
    assert (tmp_path / "afile").read_text() == "x" and (tmp_path / "busy" / "notes.txt").read_text() == "mine"
    assert not any(p.name.startswith(".s") for p in tmp_path.iterdir())  # no temporary folders left


def test_output_is_replaced_whole_or_not_at_all(runs, tmp_path, monkeypatch):
    from plan.viewer import pages, site as S

    out = tmp_path / "site"
    S.build_site([runs["root"] / "single"], out)
    before = (out / "index.html").read_text()
    assert "results/single" not in before and "single" in before
    # a site inside its own input folder is never read back as runs
    S.build_site([runs["root"] / "seeds"], runs["root"] / "seeds" / "view")
    try:
        again = S.build_site([runs["root"] / "seeds"], runs["root"] / "seeds" / "view")
        assert again["runs"] == 3
    finally:
        shutil.rmtree(runs["root"] / "seeds" / "view")

    def broken(*a, **k):
        raise RuntimeError("disk full")
    monkeypatch.setattr(pages, "index_page", broken)
    with pytest.raises(RuntimeError):
        S.build_site([runs["root"] / "seeds"], out)
    assert (out / "index.html").read_text() == before  # the old site, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site"]  # and no half-written folder
    monkeypatch.undo()
    S.build_site([runs["root"] / "seeds"], out)
    assert "seed_2" in (out / "index.html").read_text() and not (out / "runs" / "single").exists()


def test_unfinished_run_is_shown_with_its_steps(runs, tmp_path):
    from plan.viewer.site import build_site

    run = tmp_path / "results" / "unfinished"
    shutil.copytree(runs["root"] / "single", run)
    for name in ("summary.json", "trajectory.npz", "final.png", "animation.gif", "rewards.png"):
        (run / name).unlink()
    lines = (run / "steps.jsonl").read_text().splitlines()
    (run / "steps.jsonl").write_text("\n".join(lines[:3]) + "\n" + lines[3][:20])  # a half-written line
    build_site([tmp_path / "results"], tmp_path / "site")
    page = (tmp_path / "site" / "runs" / "results-unfinished" / "index.html").read_text()
    data = json.loads(re.search(r'id="steps-data" type="application/json">(.*?)</script>', page, re.S).group(1))
    assert [r["step"] for r in data["steps"]] == [1, 2, 3]
    assert data["frames"] is not None  # from resume.npz's history
    index = (tmp_path / "site" / "index.html").read_text()
    assert "incomplete" in index


# --- in the browser --------------------------------------------------------------------------------
def _browser():
    """A headless Chromium driven by chromedriver; skips (fails under CI) when it cannot start."""
    def unavailable(why: str):
        if os.environ.get("CI"):
            pytest.fail(f"Chromium is needed in CI: {why}")
        pytest.skip(f"no headless Chromium here ({why}); install Debian's chromium and chromium-driver")
    try:
        from selenium import webdriver
        from selenium.common.exceptions import WebDriverException
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        unavailable("the selenium package is not installed (pip install -e .[dev])")
    binary = shutil.which("chromium") or "/usr/bin/chromium"
    driver_path = shutil.which("chromedriver") or "/usr/bin/chromedriver"
    if not (Path(binary).exists() and Path(driver_path).exists()):
        unavailable(f"{binary} or {driver_path} is missing")
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="flatplay-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    try:
        driver = webdriver.Chrome(service=Service(driver_path), options=options)
    except WebDriverException as e:
        shutil.rmtree(profile, ignore_errors=True)
        unavailable(str(e).strip().splitlines()[0])
    driver.set_page_load_timeout(60)
    driver.flatplay_profile = profile
    return driver


@pytest.fixture(scope="module")
def browser():
    driver = _browser()
    yield driver
    driver.quit()
    shutil.rmtree(driver.flatplay_profile, ignore_errors=True)


def open_page(driver, path: Path, fragment: str = ""):
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get("about:blank")  # a new load even when only the #fragment differs
    driver.get(path.as_uri() + fragment)
    WebDriverWait(driver, 30).until(lambda d: d.execute_script("return document.body.dataset.ready === '1'"))


def console_errors(driver) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]


def visible_cards(driver) -> list[str]:
    return driver.execute_script(
        "return Array.from(document.querySelectorAll('#grid > li.card')).filter(c => !c.hidden)"
        ".map(c => c.querySelector('h2 a').textContent)")


def test_grid_sorts_and_filters_in_chromium(browser, runs, site, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    open_page(browser, site / "index.html")
    browser.save_screenshot(str(tmp_path / "grid.png"))
    all_runs = summaries(runs["root"])
    shown = visible_cards(browser)
    assert sorted(shown) == sorted(all_runs)
    assert browser.find_element(By.ID, "count").text == "showing 8 of 8 runs"
    # every card shows its images, its top class and its reward
    for card in browser.find_elements(By.CSS_SELECTOR, "#grid > li.card"):
        label = card.find_element(By.CSS_SELECTOR, "h2 a").text
        assert len(card.find_elements(By.TAG_NAME, "img")) == 2
        text = card.text
        assert f"{all_runs[label]['reward']:.4g}" in text and all_runs[label]["top_class"] in text
        verdict = all_runs[label].get("judge")
        assert ("judge\n" in text) == (verdict is not None)
        if verdict is not None:
            assert f"judge\n{verdict['category']} ({verdict['score']:.2f})" in text
            assert ("not recognized" not in text) == bool(verdict["recognized"])
    # sort by reward, then descending
    Select(browser.find_element(By.ID, "sort-key")).select_by_value("reward")
    by_reward = sorted(all_runs, key=lambda k: all_runs[k]["reward"])
    assert visible_cards(browser) == by_reward
    browser.find_element(By.ID, "sort-dir").click()
    assert visible_cards(browser) == by_reward[::-1]
    assert browser.find_element(By.ID, "sort-dir").get_attribute("aria-pressed") == "true"
    browser.save_screenshot(str(tmp_path / "grid_sorted.png"))
    # filter by sweep setting, then by a number
    Select(browser.find_element(By.ID, "filter-key")).select_by_value("setting")
    box = browser.find_element(By.ID, "filter-value")
    box.send_keys("=rair-1.0")
    assert sorted(visible_cards(browser)) == ["results/sweep/rair-1.0/seed_0", "results/sweep/rair-1.0/seed_1"]
    assert browser.find_element(By.ID, "count").text == "showing 2 of 8 runs"
    browser.find_element(By.ID, "filter-clear").click()
    Select(browser.find_element(By.ID, "filter-key")).select_by_value("steps")
    box.send_keys(">=5")
    assert sorted(visible_cards(browser)) == sorted(k for k, s in all_runs.items() if s["steps"] >= 5)
    browser.save_screenshot(str(tmp_path / "grid_filtered.png"))
    # the state is in the address (#fragment): a link to it opens the same view
    fragment = browser.execute_script("return location.hash")
    assert fragment == "#sort=reward&dir=desc&fkey=steps&f=%3E%3D5"
    open_page(browser, site / "index.html", "#sort=reward&dir=desc&fkey=group&f=%3Dresults%2Fseeds")
    seeds = sorted((k for k in all_runs if k.startswith("results/seeds/")), key=lambda k: -all_runs[k]["reward"])
    assert visible_cards(browser) == seeds
    assert console_errors(browser) == []


def test_step_slider_updates_image_and_numbers_in_chromium(browser, runs, site, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    run_dir = runs["root"] / "single"
    records = [json.loads(line) for line in (run_dir / "steps.jsonl").read_text().splitlines()]
    with np.load(run_dir / "trajectory.npz") as d:
        states = d["states"]
    open_page(browser, site / "runs" / "results-single" / "index.html")
    slider = browser.find_element(By.ID, "step")
    frame = browser.find_element(By.ID, "frame")
    n = len(states) - 1
    assert slider.get_attribute("value") == str(n) and browser.find_element(By.ID, "step-out").text == str(n)

    def cell(key):
        return browser.find_element(By.CSS_SELECTOR, f'#terms td[data-key="{key}"]').text

    def shot(name):
        path = tmp_path / name
        frame.screenshot(str(path))
        return path.read_bytes()

    assert cell("reward") == f"{records[-1]['reward']:.4g}"
    last_png = shot("frame_last.png")
    slider.send_keys(Keys.HOME)  # keyboard: the slider is a focusable range input
    assert browser.find_element(By.ID, "step-out").text == "0"
    assert frame.get_attribute("data-step") == "0"
    first_png = shot("frame_0.png")
    assert "initial state" in browser.find_element(By.ID, "terms").text
    slider.send_keys(Keys.ARROW_RIGHT)
    assert browser.find_element(By.ID, "step-out").text == "1" and frame.get_attribute("data-step") == "1"
    from plan.viewer.data import step_rows
    from plan.viewer.pages import fmt

    row = step_rows(records[:1])[0]
    assert {"reward", "terms.semantics", "terms.regularity", "weights.regularity", "entropy", "top_prob"} <= set(row)
    for key, value in row.items():  # every number of the step, written as the Python side writes it
        if key not in ("step", "action"):
            assert cell(key) == fmt(value), key
    assert cell("reward") == f"{records[0]['reward']:.4g}" and cell("top_class") == records[0]["top_class"]
    assert slider.get_attribute("aria-valuetext").startswith("step 1: top class")
    if not np.array_equal(states[0], states[-1]):
        assert first_png != last_png  # a different state, a different picture
    # the buttons are keyboard-reachable real buttons
    nxt = browser.find_element(By.ID, "next")
    nxt.send_keys(Keys.ENTER)
    assert browser.find_element(By.ID, "step-out").text == "2"
    assert cell("reward") == f"{records[1]['reward']:.4g}"
    browser.find_element(By.ID, "last").click()
    assert browser.find_element(By.ID, "step-out").text == str(n)
    assert shot("frame_again.png") == last_png
    browser.save_screenshot(str(tmp_path / "run_page.png"))
    text = browser.find_element(By.CSS_SELECTOR, "pre.config").text
    assert "horizon: 3" in text and str(runs["scorer"].parent) not in text
    assert console_errors(browser) == []


def test_keyboard_reaches_a_run_and_the_compare_page_in_chromium(browser, runs, site, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    open_page(browser, site / "index.html")
    body = browser.find_element(By.TAG_NAME, "body")
    body.send_keys(Keys.TAB)
    seen = []
    for _ in range(40):  # tab through the page until the first run's link has the focus
        active = browser.switch_to.active_element
        seen.append(active.tag_name)
        if active.tag_name == "a" and active.get_attribute("href").endswith("/index.html") \
                and "/runs/" in active.get_attribute("href"):
            break
        active.send_keys(Keys.TAB)
    else:
        pytest.fail(f"no run link reached by Tab: {seen}")
    target = active.get_attribute("href")
    active.send_keys(Keys.ENTER)
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(browser, 30).until(lambda d: d.current_url == target)
    # the compare page: one row per model, sortable by a header button
    (link,) = [a for a in re.findall(r'href="(compare/[^"]+)"', (site / "index.html").read_text())]
    open_page(browser, site / link)
    rows = browser.find_elements(By.CSS_SELECTOR, "table.data tbody tr")
    import csv

    with open(runs["root"] / "compare" / "metrics.csv", newline="") as f:
        expected = list(csv.DictReader(f))
    assert len(rows) == len(expected) == 2
    assert [r.find_element(By.TAG_NAME, "th").text for r in rows] == [e["model"] for e in expected]
    header = browser.find_element(By.CSS_SELECTOR, 'thead button.sort[data-col="0"]')
    header.send_keys(Keys.ENTER)
    header.send_keys(Keys.ENTER)  # second press: descending
    rows = browser.find_elements(By.CSS_SELECTOR, "table.data tbody tr")
    names = [r.find_element(By.TAG_NAME, "th").text for r in rows]
    assert names == sorted((e["model"] for e in expected), reverse=True)
    assert len(browser.find_elements(By.CSS_SELECTOR, "img.plot")) >= 3
    browser.save_screenshot(str(tmp_path / "compare.png"))
    assert console_errors(browser) == []


# --- load time (not a test: python tests/test_viewer.py --bench N) ------------------------------------
def bench(n_runs: int, keep: Path | None = None, steps: int = 30) -> None:
    """Make ``n_runs`` real runs (one ``--seeds`` folder), write the site and time loading its grid
    page in headless Chromium (navigation start to the load event, and to the grid script's ready)."""
    import time

    from selenium.webdriver.support.ui import WebDriverWait

    sys.path.insert(0, str(Path(__file__).parent))
    from plan.viewer.site import build_site

    work = Path(keep) if keep else Path(tempfile.mkdtemp(prefix="flatplay-view-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    from helpers_clip import make_tiny_flatnet_export

    if not (work / "runs" / "aggregate.json").exists():
        scorer = make_tiny_flatnet_export(work / "flatnet.safetensors")
        cfg = plan_config(work / "cfg.yaml", scorer, max_steps=steps)
        from plan.cli import main

        main(["--config", str(cfg), "--out", str(work / "runs"), "--seeds", f"0-{n_runs - 1}"])
    t0 = time.perf_counter()
    result = build_site([work / "runs"], work / "site")
    print(f"site of {result['runs']} runs written in {time.perf_counter() - t0:.1f} s")
    pytest_skip = pytest.skip.Exception
    try:
        driver = _browser()
    except pytest_skip as e:
        print(e)
        return
    try:
        script = ("const n = performance.getEntriesByType('navigation')[0];"
                  "return [n.domContentLoadedEventEnd, n.loadEventEnd, +(document.body.dataset.readyMs || 0)];")
        times = []
        for _ in range(5):
            open_page(driver, work / "site" / "index.html")
            WebDriverWait(driver, 30).until(lambda d: d.execute_script(
                "const n = performance.getEntriesByType('navigation')[0]; return n.loadEventEnd > 0"))
            times.append(driver.execute_script(script))
        for dom, load, ready in times:
            print(f"grid: DOMContentLoaded {dom:.0f} ms, load event {load:.0f} ms, sorted and filtered at {ready:.0f} ms")
        print(f"{result['runs']} runs: median load event {np.median([t[1] for t in times]):.0f} ms")
        run_page = sorted((work / "site" / "runs").iterdir())[0] / "index.html"
        loads = []
        for _ in range(5):
            open_page(driver, run_page)
            WebDriverWait(driver, 30).until(lambda d: d.execute_script(
                "const n = performance.getEntriesByType('navigation')[0]; return n.loadEventEnd > 0"))
            loads.append(driver.execute_script(script)[1])
        print(f"run page ({steps} steps): median load event {np.median(loads):.0f} ms")
    finally:
        driver.quit()


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser()
    parser.add_argument("--bench", type=int, default=100)
    parser.add_argument("--keep", default=None)
    parser.add_argument("--steps", type=int, default=30)
    a = parser.parse_args()
    bench(a.bench, Path(a.keep) if a.keep else None, a.steps)
