"""report.html in a real browser: Debian's headless Chromium, driven over the Chrome DevTools
Protocol (a small client on aiohttp's websockets; nothing is downloaded).

The page must load from the file with no console error and no network request, every results
table must hold the numbers of the run folders' summary.csv (read from the DOM), every paper
column the numbers of the paper's data file, the claims checklist the verdicts the rule gives
on those numbers, and the decision browser must show the decision picked by trial and step.
A screenshot is saved into the test's tmp folder. Skipped, saying how to install it, where
Chromium is not installed (``.ci/run`` installs it)."""

from __future__ import annotations

import asyncio
import base64
import csv
import json
import math
import re
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any, Iterator

import pytest

from oslkit.report import build_report, load_paper
from oslkit.report.claims import VERDICTS

from _reportruns import PAPER, paper_data, published

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None,
    reason="needs Debian's chromium for the real-browser test: apt-get install chromium")

aiohttp = pytest.importorskip("aiohttp", reason="the CDP client uses aiohttp's websockets")


# ----------------------------------------------------------------------------- a CDP client
class Chromium:
    """Headless Chromium with one page, driven over the DevTools protocol (flat sessions)."""

    def __init__(self, profile: Path) -> None:
        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu",
             "--disable-dev-shm-usage", "--no-first-run", "--no-default-browser-check",
             "--disable-extensions", "--disable-background-networking", "--disable-sync",
             "--disable-component-update", "--mute-audio", "--hide-scrollbars",
             "--remote-debugging-port=0", f"--user-data-dir={profile}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (port_file.exists() and len(port_file.read_text().splitlines()) >= 2):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"chromium did not start (exit status {self.proc.poll()})")
            time.sleep(0.05)
        port, path = port_file.read_text().splitlines()[:2]
        self.url = f"ws://127.0.0.1:{port}{path}"
        self.loop = asyncio.new_event_loop()
        self.events: list[dict] = []
        self._id = 0
        self._pending: dict[int, asyncio.Future] = {}
        self.loop.run_until_complete(self._connect())

    async def _connect(self) -> None:
        self.http = aiohttp.ClientSession()
        self.ws = await self.http.ws_connect(self.url, max_msg_size=0)
        self.reader = self.loop.create_task(self._read())
        target = await self._send("Target.createTarget", {"url": "about:blank"})
        attached = await self._send("Target.attachToTarget",
                                    {"targetId": target["targetId"], "flatten": True})
        self.session = attached["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            await self._send(f"{domain}.enable", session=True)
        await self._send("Emulation.setDeviceMetricsOverride",
                         {"width": 1280, "height": 900, "deviceScaleFactor": 1, "mobile": False},
                         session=True)

    async def _read(self) -> None:
        async for msg in self.ws:
            data = json.loads(msg.data)
            if "id" in data and data["id"] in self._pending:
                self._pending.pop(data["id"]).set_result(data)
            else:
                self.events.append(data)

    async def _send(self, method: str, params: dict | None = None, session: bool = False) -> dict:
        self._id += 1
        message: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = self.session
        future = self.loop.create_future()
        self._pending[self._id] = future
        await self.ws.send_str(json.dumps(message))
        reply = await asyncio.wait_for(future, 30)
        if "error" in reply:
            raise RuntimeError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def send(self, method: str, params: dict | None = None) -> dict:
        return self.loop.run_until_complete(self._send(method, params, session=True))

    def load(self, url: str) -> None:
        self.events.clear()
        self.send("Page.navigate", {"url": url})
        deadline = time.monotonic() + 30
        while not any(e.get("method") == "Page.loadEventFired" for e in self.events):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url} did not load")
            self.loop.run_until_complete(asyncio.sleep(0.05))

    def evaluate(self, expression: str) -> Any:
        result = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                "awaitPromise": True})
        if "exceptionDetails" in result:
            raise AssertionError(f"page script failed: {result['exceptionDetails']}")
        return result["result"].get("value")

    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries since the last load."""
        out = []
        for e in self.events:
            method, p = e.get("method"), e.get("params", {})
            if method == "Runtime.exceptionThrown":
                out.append(json.dumps(p.get("exceptionDetails", {}))[:500])
            elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                args = p.get("args", [])
                out.append(" ".join(str(a.get("value", a.get("description"))) for a in args))
            elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append(p["entry"].get("text", ""))
        return out

    def requests(self) -> list[str]:
        return [e["params"]["request"]["url"] for e in self.events
                if e.get("method") == "Network.requestWillBeSent"]

    def screenshot(self, path: Path) -> Path:
        height = int(self.evaluate("document.documentElement.scrollHeight"))
        self.send("Emulation.setDeviceMetricsOverride",
                  {"width": 1280, "height": min(height, 12000), "deviceScaleFactor": 1,
                   "mobile": False})
        shot = self.send("Page.captureScreenshot", {"format": "png"})
        path.write_bytes(base64.b64decode(shot["data"]))
        return path

    def close(self) -> None:
        async def _close() -> None:
            await self.ws.close()
            await self.http.close()
            self.reader.cancel()
        try:
            self.loop.run_until_complete(_close())
        finally:
            self.loop.close()
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Chromium]:
    chromium = Chromium(tmp_path_factory.mktemp("chromium-profile"))
    yield chromium
    chromium.close()


# ----------------------------------------------------------------------------- helpers
def _summary(job: Path) -> dict[str, str]:
    with open(job / "summary.csv", newline="", encoding="utf-8") as fh:
        return next(csv.DictReader(fh))


#: every results row with numbers: its job, table, and the SR/TD/ST cells' data-* and text
_ROWS_JS = """JSON.stringify(
  Array.from(document.querySelectorAll("table.results tbody tr[data-job]"))
  .filter(function (tr) { return tr.querySelector("td.sr").hasAttribute("data-trials"); })
  .map(function (tr) {
    function cell(c) {
      var td = tr.querySelector("td." + c), d = {};
      for (var k in td.dataset) { d[k] = td.dataset[k]; }
      d.text = td.textContent;
      return d;
    }
    return {job: tr.dataset.job, section: tr.closest("table").dataset.section,
            sr: cell("sr"), td: cell("td"), st: cell("st")};
  }))"""


def _check_rows_against_summaries(rows: list[dict], folder: Path) -> set[str]:
    seen = set()
    for row in rows:
        s = _summary(folder / row["job"])
        sr, td, st = row["sr"], row["td"], row["st"]
        assert int(sr["successes"]) == int(s["successes"]) and int(sr["trials"]) == int(s["trials"])
        for attr, column in (("ciLow", "success_ci_low"), ("ciHigh", "success_ci_high"),
                             ("sr", "success_rate")):
            assert float(sr[attr]) == float(s[column]), (row["job"], attr)
        assert float(td["mean"]) == float(s["distance_m_mean"])
        assert float(td["sd"]) == float(s["distance_m_sd"])
        assert float(st["mean"]) == float(s["time_s_mean"])
        assert float(st["sd"]) == float(s["time_s_sd"])
        # and the text a person reads says the same, rounded
        m = re.fullmatch(r"(\d+)/(\d+) = ([\d.]+) \[([\d.]+), ([\d.]+)\]", sr["text"])
        assert m, sr["text"]
        assert (int(m[1]), int(m[2])) == (int(s["successes"]), int(s["trials"]))
        for got, column in zip(m.groups()[2:],
                               ("success_rate", "success_ci_low", "success_ci_high")):
            assert math.isclose(float(got), float(s[column]), abs_tol=0.005 + 1e-9)
        mean, sd = (float(x) for x in td["text"].split(" ± "))
        assert math.isclose(mean, float(s["distance_m_mean"]), abs_tol=0.005 + 1e-9)
        assert math.isclose(sd, float(s["distance_m_sd"]), abs_tol=0.005 + 1e-9)
        mean, sd = (float(x) for x in st["text"].split(" ± "))
        assert math.isclose(mean, float(s["time_s_mean"]), abs_tol=0.05 + 1e-9)
        assert math.isclose(sd, float(s["time_s_sd"]), abs_tol=0.05 + 1e-9)
        seen.add(row["job"])
    return seen


#: every row of a paper's table: its table and label, and the paper cells' data-* and text
_PAPER_JS = """JSON.stringify(
  Array.from(document.querySelectorAll("table.results tbody tr[data-row-id]"))
  .filter(function (tr) { return tr.dataset.group === "paper"; })
  .map(function (tr) {
    function cell(c) {
      var td = tr.querySelector("td." + c), d = {};
      for (var k in td.dataset) { d[k] = td.dataset[k]; }
      d.text = td.textContent;
      return d;
    }
    return {table: tr.dataset.table, row: tr.dataset.row, id: tr.dataset.rowId,
            sr: cell("paper-sr"), td: cell("paper-td"), st: cell("paper-st")};
  }))"""


def _check_paper_columns(rows: list[dict]) -> set[tuple[int, str]]:
    """Every paper cell in the DOM holds the data file's number, as data-* and as text."""
    data = paper_data()
    seen = set()
    for row in rows:
        table = int(row["table"])
        (r,) = [r for label, r in published(data, table) if label == row["row"]]
        if "sr" in r:
            k, n = r["sr"]
            assert (int(row["sr"]["successes"]), int(row["sr"]["trials"])) == (k, n)
            assert float(row["sr"]["value"]) == k / n
            assert row["sr"]["text"] == f"{k}/{n} = {k / n:.2f}"
        else:
            assert float(row["sr"]["value"]) == r["sr_fraction"]
        assert float(row["td"]["value"]) == r["td_m"] and float(row["td"]["text"]) == r["td_m"]
        assert float(row["st"]["value"]) == r["st_s"] and float(row["st"]["text"]) == r["st_s"]
        seen.add((table, row["row"]))
    return seen


# ----------------------------------------------------------------------------- tests
def test_the_report_in_headless_chromium(browser: Chromium, sweep: Path, tmp_path: Path) -> None:
    paths = build_report(sweep)
    browser.load(paths.html.resolve().as_uri())
    assert browser.errors() == []
    outside = [u for u in browser.requests() if not u.startswith(("file:", "data:", "about:"))]
    assert outside == [], f"the report fetched {outside}: it must be self-contained"
    assert browser.evaluate("document.title") == load_paper(PAPER).title
    images = browser.evaluate("Array.from(document.images).map("
                              "function (i) { return [i.complete, i.naturalWidth]; })")
    assert images and all(ok and width > 100 for ok, width in images)

    rows = json.loads(browser.evaluate(_ROWS_JS))
    seen = _check_rows_against_summaries(rows, sweep)
    assert seen == {"0", "1", "2"}  # every job's row, each in its paper table
    sections = {(r["section"], r["job"]) for r in rows}
    assert {("table-4", "0"), ("table-5", "1"), ("table-2", "2"), ("table-5", "2")} <= sections
    # the paper's columns: every published row of the tables shown, with the data file's numbers
    shown = _check_paper_columns(json.loads(browser.evaluate(_PAPER_JS)))
    assert shown == {(t, label) for t in (2, 4, 5) for label, _ in published(paper_data(), t)}
    # the claims checklist opens the page, one row per claim, each with a verdict
    claims = json.loads(browser.evaluate(
        'JSON.stringify(Array.from(document.querySelectorAll("table.claims tr[data-claim]"))'
        '.map(function (tr) { return [tr.dataset.claim, tr.dataset.verdict,'
        ' tr.querySelector("td.verdict").textContent]; }))'))
    assert [c[0] for c in claims] == [c.id for c in load_paper(PAPER).claims]
    assert all(v in VERDICTS and v in text for _, v, text in claims)
    assert browser.evaluate('document.querySelector("h1").nextElementSibling.id') == "claims"

    # the decision browser: pick job 2, a trial and a step as a person would (select + change)
    lines = (sweep / "2" / "decisions.jsonl").read_text(encoding="utf-8").splitlines()
    records = [json.loads(line) for line in lines]
    pick = records[len(records) // 2]
    shown = browser.evaluate(f"""(function () {{
      function choose(id, value) {{ var s = document.getElementById(id); s.value = String(value);
        s.dispatchEvent(new Event("change")); return s.value; }}
      var jobs = Array.from(document.getElementById("db-job").options);
      choose("db-job", jobs.filter(function (o) {{
        return o.textContent.indexOf("2:") === 0; }})[0].value);
      choose("db-trial", {pick["trial"]});
      choose("db-step", {pick["step"]});
      var a = document.getElementById("db-action");
      function texts(selector, cell) {{
        return Array.from(document.querySelectorAll(selector)).map(function (n) {{
          return cell === undefined ? n.textContent : n.cells[cell].textContent; }});
      }}
      return {{trial: a.dataset.trial, step: a.dataset.step, action: a.dataset.action,
        text: a.textContent,
        scenario: document.getElementById("db-scenario").textContent,
        scores: texts("#db-retrieved tbody tr", 1), retrieved: texts("#db-retrieved tbody tr", 3),
        replies: texts("#db-replies pre"), prompt: texts("#db-prompt details pre")}};
    }})()""")
    assert (int(shown["trial"]), int(shown["step"])) == (pick["trial"], pick["step"])
    assert int(shown["action"]) == pick["action"] and pick["label"] in shown["text"]
    assert shown["scenario"] == pick["scenario"]
    assert shown["scores"] == [f"{e['score']:.4f}" for e in pick["retrieved"]]
    assert shown["retrieved"] == [e["scenario"] for e in pick["retrieved"]]
    assert pick["retrieved"], "the LLM job should have retrieved experiences"
    assert shown["replies"] == pick["replies"]
    assert shown["prompt"] == [m["content"] for m in pick["prompt"]]
    assert browser.errors() == []

    shot = browser.screenshot(tmp_path / "report.png")
    assert shot.stat().st_size > 20_000


def test_an_interrupted_sweep_renders(browser: Chromium, sweep: Path, tmp_path: Path) -> None:
    (sweep / "1" / "summary.csv").unlink()
    lines = (sweep / "1" / "trials.csv").read_text().splitlines()
    (sweep / "1" / "trials.csv").write_text("\n".join(lines[:3]) + "\n")
    (sweep / "3").mkdir()
    paths = build_report(sweep, maps=False)
    browser.load(paths.html.resolve().as_uri())
    assert browser.errors() == []
    status = json.loads(browser.evaluate(
        'JSON.stringify(Array.from(document.querySelectorAll("table.jobs tr[data-job]"))'
        '.map(function (tr) { return [tr.dataset.job, tr.cells[3].textContent]; }))'))
    assert dict(status) == {"0": "complete", "1": "incomplete: 2 of 6 trials", "2": "complete",
                            "3": "not run"}
    browser.screenshot(tmp_path / "interrupted.png")
