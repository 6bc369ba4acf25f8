"""Both reports in a real browser: headless Chromium loads report.html and a small script on the page
says what a person would see: what comes first, whether every link lands on something, whether every
plot loaded (``naturalWidth`` > 0). Skipped with its reason where Chromium is missing; in CI
(``CI=true``) a missing Chromium is a failure (``tools/install_test_deps.sh`` installs it)."""

from __future__ import annotations

import html
import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml
from gap_report_case import tiny_diagnosis
from test_acceptance_report import SMALL_PLAN

from hil_plant.cli import main
from hil_plant.gap.report import write_report

# runs after the page's load event; its answer goes into the DOM that --dump-dom prints
CHECK = """<script>
window.addEventListener("load", () => {
  const body = [...document.body.children].filter((e) => e.id !== "hil-check");
  const out = {
    first: body.slice(0, 4).map((e) => [e.tagName, e.id, e.textContent.trim().slice(0, 120)]),
    beside: [...document.querySelectorAll("div.step-body")].map((d) => {
      const img = d.querySelector("img"), list = d.querySelector("ul.step-failures");
      const a = img.getBoundingClientRect(), b = list.getBoundingClientRect();
      return [img.id, list.children.length, b.left >= a.right - 1 && b.top < a.bottom];
    }),
    images: [...document.images].map((i) => [i.id, i.complete, i.naturalWidth, i.naturalHeight]),
    links: [...document.querySelectorAll('a[href^="#"]')].map(
      (a) => [a.getAttribute("href"), document.getElementById(a.getAttribute("href").slice(1)) !== null]),
    headings: [...document.querySelectorAll("h1, h2, h3")].map((h) => [h.tagName, h.id, h.textContent]),
  };
  const pre = document.createElement("pre");
  pre.id = "hil-check";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>
"""


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is missing in CI: tools/install_test_deps.sh installs the Debian package")
        pytest.skip(
            "chromium is not installed (Debian: apt-get install chromium; tools/install_test_deps.sh)"
        )
    return found


def render(page: Path, tmp_path: Path) -> dict[str, Any]:
    """What the check script saw on ``page`` (a copy with the script, beside it so paths resolve)."""
    copy = page.with_name("_checked_" + page.name)
    copy.write_text(page.read_text(encoding="utf-8").replace("</body>", CHECK + "</body>"), encoding="utf-8")
    command = [
        chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'chromium-profile'}", "--virtual-time-budget=10000",
        "--dump-dom", copy.as_uri(),
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    start = done.stdout.find('<pre id="hil-check">')
    assert start >= 0, "the check script did not run:\n" + done.stdout[:2000]
    text = done.stdout[start + len('<pre id="hil-check">') : done.stdout.index("</pre>", start)]
    result: dict[str, Any] = json.loads(html.unescape(text))
    return result


def test_the_acceptance_report_leads_with_its_failures_in_a_browser(tmp_path: Path) -> None:
    plan = tmp_path / "small.yaml"
    plan.write_text(yaml.safe_dump(SMALL_PLAN))
    out = tmp_path / "report"
    bad = "hil_plant.acceptance.testing_controllers:HighGainController"
    assert main(["accept", str(plan), "--controller", bad, "--report", str(out), "--quiet"]) == 1
    results = json.loads((out / "results.json").read_text())
    seen = render(out / "report.html", tmp_path)
    # the title, the symptom (the high-gain loop's limit cycle), then the failures, before anything
    assert seen["first"][0][0] == "H1" and "FAIL" in seen["first"][0][2]
    assert seen["first"][1][:2] == ["P", "symptoms"]
    assert seen["first"][1][2].startswith("What the response shows: speed_rad_s oscillates at ")
    assert seen["first"][2][:2] == ["H2", "failures"]
    skipped = results["criteria_not_applicable"]
    counted = f"{results['criteria_failed']} of {results['criteria_total'] - skipped} criteria"
    assert seen["first"][2][2] == f"Failures: {counted}" + (f" ({skipped} not applicable)" if skipped else "")
    assert seen["first"][3][0] == "UL" and seen["first"][3][2].startswith("FAILED ")
    # each failing step's plot has that step's failures beside it, to its right
    failing = [step for step in results["steps"] if not step["passed"]]
    assert [row[0] for row in seen["beside"]] == [f"plot-step-{step['index'] + 1}" for step in failing]
    for (_, listed, to_the_right), step in zip(seen["beside"], failing, strict=True):
        assert listed == sum(1 for c in step["criteria"] if c["verdict"] == "fail") and to_the_right
    # every link lands on something, and every failing step has a link to its section and its plot
    assert seen["links"] and all(found for _, found in seen["links"]), seen["links"]
    hrefs = {href for href, _ in seen["links"]}
    for step in results["steps"]:
        if not step["passed"]:
            assert {f"#step-{step['index'] + 1}", f"#plot-step-{step['index'] + 1}"} <= hrefs
    # every plot loaded: one per step and the whole run
    assert len(seen["images"]) == len(results["steps"]) + 1
    for image_id, complete, width, height in seen["images"]:
        assert complete and width > 300 and height > 200, image_id


def test_the_diagnosis_report_leads_with_its_verdict_in_a_browser(tmp_path: Path) -> None:
    diagnosis = tiny_diagnosis()
    write_report(diagnosis, tmp_path / "diag")
    seen = render(tmp_path / "diag" / "report.html", tmp_path)
    assert seen["first"][0][0] == "H1"
    assert seen["first"][1][0] == "P" and seen["first"][1][2] == "Verdict: explained."
    # the one story the terminal tells too: the explanation, its size, what it closes and leaves
    assert seen["first"][2][0] == "UL" and seen["first"][2][2].startswith("the explanation: load_friction")
    signal_headings = [text for tag, _, text in seen["headings"] if tag == "H3"]
    assert signal_headings[: len(diagnosis.signals)] == diagnosis.signals
    assert len(seen["images"]) >= 3  # where, traces, spectrum, ranking: embedded, so nothing to fetch
    for image_id, complete, width, height in seen["images"]:
        assert complete and width > 300 and height > 100, image_id
