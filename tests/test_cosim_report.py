"""`pneucascade report` renders: every scenario for every controller, plots, paper values,
the synthesis summary (pole map, Bode) and the robustness histogram."""

from __future__ import annotations

import re
from html.parser import HTMLParser

from pneucascade.cosim.run import CONTROLLERS
from pneucascade.cosim.scenarios import SCENARIO_NAMES

from conftest import CONFIGS, run_cli

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _Collect(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.rows: list[list[str]] = []
        self._row: list[str] | None = None
        self._cell = False

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.images.append(dict(attrs)["src"])
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = True
            self._row.append("")

    def handle_endtag(self, tag):
        if tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None
        elif tag in ("td", "th"):
            self._cell = False

    def handle_data(self, data):
        if self._cell and self._row:
            self._row[-1] += data


def test_report_renders_every_scenario_controller_and_figure(tmp_path):
    out = tmp_path / "report"
    proc = run_cli("report", CONFIGS / "paper_rodless.toml", "--out", out, "--robustness-samples", "4")
    assert proc.returncode == 0, proc.stderr
    page = (out / "index.html").read_text()
    parsed = _Collect()
    parsed.feed(page)

    # every image the page shows exists and is a PNG
    assert parsed.images, "no plots in the report"
    for src in parsed.images:
        assert (out / src).read_bytes()[:8] == PNG_MAGIC, src
    names = set(parsed.images)
    for scenario in SCENARIO_NAMES:
        assert f"paper_rodless_{scenario}.png" in names
    for figure in ("poles", "bode", "robustness", "load_sweep"):
        assert f"paper_rodless_{figure}.png" in names

    # the metrics table: one row per scenario and controller, plus the paper's row per scenario
    rows = [r for r in parsed.rows if len(r) > 2 and r[0] in SCENARIO_NAMES]
    for scenario in SCENARIO_NAMES:
        ctrl = {re.sub(r" \(.*\)$", "", r[1]) for r in rows if r[0] == scenario}
        assert ctrl >= set(CONTROLLERS) | {"paper"}, (scenario, ctrl)
    # the paper's measured values sit beside ours (section IV-A: rise 0.045 s, settling 0.24 s)
    pulse_paper = next(r for r in rows if r[0] == "pulse" and r[1].startswith("paper"))
    assert "0.045" in "".join(pulse_paper) and "0.24" in "".join(pulse_paper)
    assert "meet the paper" in page  # the robustness section's goal fraction

    # issue 10: the valve and air table (one row per scenario and controller, after the metrics
    # table's rows), a sentence per scenario on the valve, and the load sweep 0 to 5 kg
    valve_rows = [r for r in rows if len(r) == 7]
    assert {(r[0], re.sub(r" \(.*\)$", "", r[1])) for r in valve_rows} == \
        {(s, c) for s in SCENARIO_NAMES for c in CONTROLLERS}
    assert all(r[6].replace(".", "").isdigit() for r in valve_rows)     # air [NL] is a number
    assert page.count("of samples jump &gt; 1 V") == len(SCENARIO_NAMES) * len(CONTROLLERS) + 0
    sweep = [r for r in parsed.rows if r[:2] in (["cascade", "told"], ["cascade", "untold"],
                                                 ["sliding-mode", "told"], ["sliding-mode", "untold"])]
    assert len(sweep) == 4 and all(len(r) == 2 + 6 for r in sweep)      # payloads 0, 1, ..., 5 kg
    assert "Load sweep" in page


def test_report_and_plot_targets_that_cannot_be_written_are_one_line_errors(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("keep me")
    for args, key in ((("report", CONFIGS / "paper_rodless.toml", "--out", target), "--out"),
                      (("simulate", CONFIGS / "paper_rodless.toml", "--scenario", "pulse", "--plot",
                        tmp_path / "missing" / "x.png"), "--plot")):
        proc = run_cli(*args)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and key in lines[0] and "Traceback" not in proc.stderr
    assert target.read_text() == "keep me"   # nothing written over the user's file
