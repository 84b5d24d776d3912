"""`pneucascade report` renders: every scenario for every controller, plots, paper values,
the synthesis summary (pole map, Bode) and the robustness histogram."""

from __future__ import annotations

import re
from html.parser import HTMLParser

from pneucascade import __version__
from pneucascade.config import config_hash, load_config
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
    out = tmp_path / "missing" / "parents" / "report"   # created with its parents (issue 11, item 1)
    proc = run_cli("report", CONFIGS / "paper_rodless.toml", "--out", out, "--robustness-samples", "4")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("index.html") == 1
    page = (out / "index.html").read_text()
    # what made it: version, config hash, date; no internal wording; gamma to 4 significant digits
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    assert f"pneucascade {__version__}; paper_rodless config hash {config_hash(cfg)[:16]}; written 20" in page
    assert "model/'s" not in page and "cosim/robustness.py" not in page
    from pneucascade.cosim.report import GENERATOR_META

    assert GENERATOR_META in page[:500]   # so that a later run may replace it (and only it)
    gamma = re.search(r"γ \(LMI\) ([0-9.e+-]+),", page)
    assert gamma and len(gamma.group(1).replace(".", "").lstrip("0")) <= 4, gamma
    # load-step has its own columns: peak deviation and recovery; the pulse has no load (n/a)
    parsed0 = _Collect()
    parsed0.feed(page)
    head = next(r for r in parsed0.rows if r and r[0] == "scenario")
    i_peak, i_rec = head.index("load: peak deviation [deg]"), head.index("load: recovery 2 % [s]")
    casc = {r[0]: r for r in parsed0.rows if len(r) > 2 and r[1].startswith("cascade")}
    assert float(casc["load-step"][i_peak]) > 0 and casc["load-step"][i_rec] not in ("", "n/a")
    assert casc["pulse"][i_peak] == "n/a" and "–" not in page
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

    # issue 10: the valve and air columns of the metrics table (a number for every scenario and
    # controller), a sentence per scenario on the valve, and the load sweep 0 to 5 kg
    head = next(r for r in parsed.rows if r and r[0] == "scenario")
    i_tv, i_air = head.index("valve TV [V/s]"), head.index("air [NL]")
    ours = [r for r in rows if not r[1].startswith("paper")]
    assert {(r[0], re.sub(r" \(.*\)$", "", r[1])) for r in ours} == {(s, c) for s in SCENARIO_NAMES for c in CONTROLLERS}
    assert all(float(r[i_tv]) >= 0 and float(r[i_air]) > 0 for r in ours)
    assert page.count("of samples jump &gt; 1 V") == len(SCENARIO_NAMES) * len(CONTROLLERS)
    sweep = [r for r in parsed.rows if r[:2] in (["cascade", "told"], ["cascade", "untold"],
                                                 ["sliding-mode", "told"], ["sliding-mode", "untold"])]
    assert len(sweep) == 4 and all(len(r) == 2 + 6 for r in sweep)      # payloads 0, 1, ..., 5 kg
    assert "Load sweep" in page

    # issue 16: the fault page, linked from the index: one figure per fault kind (cosim/faults.py),
    # each a PNG, with cascade and sliding mode side by side and the status flags the cascade raised
    from pneucascade.cosim.faults import KINDS

    assert "href='faults.html'" in page
    faults = (out / "faults.html").read_text()
    fp = _Collect()
    fp.feed(faults)
    assert sorted(fp.images) == sorted(f"paper_rodless_fault_{k}.png" for k in KINDS)
    for src in fp.images:
        assert (out / src).read_bytes()[:8] == PNG_MAGIC, src
    assert faults.count("<b>cascade</b>") == len(KINDS) and faults.count("<b>sliding-mode</b>") == len(KINDS)
    assert "BAD_INPUT" in faults and "SENSOR_FAULT" in faults     # the dropouts and the glitch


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


def _capture_figures(monkeypatch):
    """Record every matplotlib figure saved, instead of only its PNG."""
    import matplotlib.figure

    saved = []
    real = matplotlib.figure.Figure.savefig

    def spy(self, *a, **k):
        saved.append(self)
        return real(self, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    return saved


def test_pole_maps_have_a_region_legend_and_their_own_titles(tmp_path, monkeypatch):
    from pneucascade.cosim import report

    saved = _capture_figures(monkeypatch)
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    report.pole_map(cfg, tmp_path / "a.png")
    report.pole_map(cfg, tmp_path / "b.png", title="high-gain title")
    titles = [f.axes[0].get_title() for f in saved]
    assert titles[0] == "paper_rodless: inner-loop poles and LMI region" and titles[1] == "high-gain title"
    legend = [t.get_text() for t in saved[0].axes[0].get_legend().get_texts()]
    assert legend[0].startswith("LMI region") and "closed-loop poles" in legend


def test_inner_reference_is_drawn_on_top_and_histogram_ends_at_2_deg(tmp_path, monkeypatch):
    from pneucascade.cosim import robustness as rb
    from pneucascade.cosim.plots import plot_runs
    from pneucascade.cosim.run import simulate

    saved = _capture_figures(monkeypatch)
    cfg = load_config(CONFIGS / "paper_rodless.toml")
    plot_runs([simulate(cfg, "pulse", "cascade")], tmp_path / "p.png")
    ax2 = saved[0].axes[1]
    ref = next(ln for ln in ax2.get_lines() if ln.get_label().endswith("inner reference"))
    meas = next(ln for ln in ax2.get_lines() if ln.get_label().endswith("measured"))
    assert ref.get_zorder() > meas.get_zorder() and ref.get_color() != meas.get_color()
    res = rb.run_robustness(cfg, 2, seed=0, jobs=1)
    rb.histogram_png(res, tmp_path / "h.png")
    labels = [t.get_text() for t in saved[1].axes[0].get_xticklabels()]
    assert labels[-1] == "≥ 2°", labels


def test_pole_map_shading_is_the_regions_own_membership():
    """The batched shading equals region.contains point by point (synthesis/regions.py)."""
    import numpy as np

    from pneucascade.cosim.report import _inside
    from pneucascade.synthesis.regions import from_spec

    cfg = load_config(CONFIGS / "paper_rodless.toml", [
        'controller.hinf.region=[{kind="disk",center=-300.0,radius=60.0},{kind="sector",min_damping=0.9}]'])
    region = from_spec(cfg.controller.hinf.region)
    xs, ys = np.linspace(-420, 20, 37), np.linspace(-90, 90, 23)
    want = np.array([[region.contains(complex(x, y)) for x in xs] for y in ys], dtype=float)
    got = _inside(region, xs, ys)
    assert 0 < got.sum() < got.size and np.array_equal(got, want)


def test_report_overwrites_only_its_own_index(tmp_path):
    """A previous report's index.html may be replaced; a user's own index.html is refused and kept."""
    from pneucascade.commands.report import _is_a_report
    from pneucascade.cosim.report import GENERATOR_META

    ours, theirs = tmp_path / "ours.html", tmp_path / "site" / "index.html"
    ours.write_text(f"<!doctype html><html><head><meta charset='utf-8'>{GENERATOR_META}<title>x</title>")
    theirs.parent.mkdir()
    theirs.write_text("<html>my project page</html>")
    assert _is_a_report(ours) and not _is_a_report(theirs)
    proc = run_cli("report", CONFIGS / "paper_rodless.toml", "--out", theirs.parent, "--robustness-samples", "0")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "not a pneucascade report" in lines[0]
    assert theirs.read_text() == "<html>my project page</html>" and [p.name for p in theirs.parent.iterdir()] == ["index.html"]
