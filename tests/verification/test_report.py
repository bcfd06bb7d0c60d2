"""The report page (issue 17): a table of contents whose links all resolve, a caption for every figure,
the failing metric in a FAIL row of the summary, the resolution in the summary, progress lines while
it runs, and Fig. 11's panels titled with their own runs. Built from made-up results: no rung runs."""

from __future__ import annotations

import ast
import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from pysph2d import progress
from pysph2d.verification import bench, captions, cola, fig11_outlines, registry, report
from pysph2d.verification.common import RungResult
from pysph2d.verification.paper_runs import Run

VERIFICATION = Path(report.__file__).resolve().parent


def _rung(name: str, failing: bool) -> RungResult:
    """A made-up rung whose headline error passes; with failing=True another metric misses its tolerance."""
    return RungResult(
        name,
        f"what {name} tests",
        {"L1_error": 0.01, "front_spread": 3.6 if failing else 1.0},
        {"L1_error": {"max": 0.05}, "front_spread": {"max": 2.0}},
        figures=["ritter.png"],
        error_metric="L1_error",
    )


def _sections() -> list[report.Section]:
    return [
        report.Section(
            "Paper reproduction",
            "<h3>Paper against this code</h3><p>x</p><h3>All runs</h3>"
            + captions.figure_html("paper_fig11_outlines.png"),
            anchor="paper",
        ),
        report.Section("Speed", "<p>table</p>", anchor="bench"),
    ]


class _Page(HTMLParser):
    """ids, internal links, images (with alt) and figure captions of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.ids: list[str] = []
        self.links: list[str] = []
        self.imgs: list[dict[str, str | None]] = []
        self.captions = 0
        self.h2_ids: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if a.get("id"):
            self.ids.append(str(a["id"]))
            if tag == "h2":
                self.h2_ids.append(str(a["id"]))
        if tag == "a" and (a.get("href") or "").startswith("#"):
            self.links.append(str(a["href"])[1:])
        if tag == "img":
            self.imgs.append(a)
        if tag == "figcaption":
            self.captions += 1


def _parse(page: str) -> _Page:
    p = _Page()
    p.feed(page)
    return p


def _page(quick: bool = False) -> str:
    return report.render([_rung("alpha", False), _rung("beta", True)], _sections(), {"quick": quick})


def test_toc_links_resolve_and_every_section_is_in_it():
    page = _parse(_page())
    assert page.links and set(page.links) <= set(page.ids)
    assert len(page.ids) == len(set(page.ids))  # no id twice
    toc = _page().split("<nav id='contents'>")[1].split("</nav>")[0]
    for h2 in page.h2_ids:
        if h2 != "contents":
            assert f"href='#{h2}'" in toc, h2  # every section, not only the rungs
    for target in ("alpha", "beta", "paper-all-runs", "summary", "provenance", "bench"):
        assert f"href='#{target}'" in toc


def test_every_image_has_a_caption_and_a_sentence_as_alt_text():
    page = _parse(_page())
    assert page.imgs and page.captions == len(page.imgs)
    for img in page.imgs:
        alt = img.get("alt") or ""
        assert len(alt.split()) > 8 and not alt.endswith(".png") and "Look for" in alt, alt


def test_every_figure_a_verification_module_writes_has_a_caption():
    """A new figure without a caption fails here (file names from save_figure(...) and FILE = ...)."""
    names: set[str] = set()
    for path in VERIFICATION.glob("*.py"):
        if path.name == "captions.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.endswith(".png"):
                names.add(node.value)
    names -= {n for n in names if "{" in n or "/" in n}
    assert len(names) >= 19
    missing = [n for n in sorted(names) if not captions.caption(n)]
    assert not missing


def test_measurement_figures_get_a_caption_from_their_name():
    text = captions.caption("measurements_grid_outside_thixotropy_tip.png")
    assert "grid_outside_thixotropy" in text and "tip displacement" in text


def _summary_row(page: str, name: str) -> str:
    summary = page.split("<h2 id='summary'>")[1].split("</table>")[0]
    return next(row for row in summary.split("<tr>") if f"href='#{name}'" in row)


def test_a_fail_row_shows_the_failing_metric_not_a_passing_one():
    page = _page()
    row = _summary_row(page, "beta")
    assert "front_spread = 3.6" in row and "≤ 2" in row and "FAIL" in row
    assert "L1_error = " not in row.split("</td>")[3]  # the error cell: not the passing one
    assert "L1_error = 0.01" in _summary_row(page, "alpha")  # a PASS row keeps the headline error
    assert report.failing_metrics(_rung("beta", True)) == ["front_spread"]


def test_the_summary_says_which_resolution_was_run():
    assert "Full resolution" in _page(False) and "Quick resolution" not in _page(False)
    quick = _page(True)
    assert "Quick resolution" in quick and "tolerances its own code applies at that resolution" in quick
    assert report.resolution_text("ritter", True).startswith("i = 10, 5, 2.5 mm")
    assert report.resolution_text("code_to_code", False).startswith("grid cells = 10, 5, 2.5, 1.25 mm")


def test_build_report_prints_progress_and_writes_a_page_whose_links_resolve(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(registry, "RUNGS", ("alpha", "beta"))
    monkeypatch.setattr(registry, "run_rung", lambda name, quick, out_dir: _rung(name, name == "beta"))
    monkeypatch.setattr(report, "SECTIONS", ("bench",))
    (tmp_path / "bench.json").write_text(json.dumps([{"name": "step_fortran", "us_per_particle_step": 0.25}]))
    summary = report.build_report(tmp_path)
    err = capsys.readouterr().err
    assert "[1/3] rung alpha: started" in err and "[2/3] rung beta: FAIL in" in err
    assert "[3/3] section bench: done in" in err and "since the report started" in err
    page = (tmp_path / "index.html").read_text()
    parsed = _parse(page)
    assert set(parsed.links) <= set(parsed.ids) and "bench" in parsed.links
    assert "step_fortran" in page and summary["bench"][0]["name"] == "step_fortran"


def test_stage_lines_count_k_of_n_and_are_silent_outside_a_stage(capsys):
    progress.step("outside any stage")
    with progress.stage("section paper", 3, upper_bound=True):
        progress.step("run k=2: tip 22.1 cm, 3 s")
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "section paper: 1 of up to 3: run k=2: tip 22.1 cm, 3 s (0 s into" in err


def test_bench_section_reads_bench_json_when_present_and_says_how_to_make_it_otherwise(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "REPO_REPORT", tmp_path / "repo_report")
    (tmp_path / "repo_report").mkdir()
    (tmp_path / "repo_report" / "bench.json").write_text(json.dumps([{"name": "neighbours", "n_particles": 7}]))
    sec = bench.build(tmp_path / "elsewhere")  # a report written away from the repository
    assert "neighbours" in sec.html and "written" in sec.html and sec.summary["bench"][0]["n_particles"] == 7
    (tmp_path / "repo_report" / "bench.json").write_text("{not json")
    sec = bench.build(tmp_path / "elsewhere")
    assert sec.summary["bench"] is None and "make bench" in sec.html and "repo_report" in sec.html


def _run(sample: str, smoothing: str) -> Run:
    return Run(
        "k=2 variable R, dt=0.006", sample, 2.0, smoothing, 0.005, 0.006, cola.flume_case(sample, 2.0, smoothing, 0.02)
    )


def test_fig11_titles_name_each_panels_own_run_and_the_grid_is_sample_by_radius():
    runs = [_run("A-W57", "variable"), _run("A-W67", "variable"), _run("A-W57", "fixed"), _run("A-W67", "fixed")]
    titles = [fig11_outlines.title(r) for r in runs]
    assert [t.split(":")[0] for t in titles] == ["A-W57", "A-W67", "A-W57", "A-W67"]
    assert "fixed R" in titles[2] and "dt = 0.006 s" in titles[0]
    assert fig11_outlines.layout(runs) == (["A-W57", "A-W67"], ["variable", "fixed"])


@pytest.mark.parametrize("name", ["ritter.png", "paper_fig11_outlines.png"])
def test_figure_html_uses_the_caption_as_alt_text(name):
    html_ = captions.figure_html(name)
    alt = re.search(r"alt='([^']*)'", html_)
    assert alt and alt[1] == re.search(r"<figcaption>(.*)</figcaption>", html_)[1]  # type: ignore[index]


def test_the_site_section_runs_the_example_and_compares_it(tmp_path):
    """The real-terrain section at --quick: the example site's maps and its comparison, no diagnosis."""
    from pysph2d.verification import site_maps

    sec = site_maps.build(tmp_path, quick=True)
    assert (tmp_path / "site_quicklook.png").is_file() and (tmp_path / "site_site.png").is_file()
    comp = sec.summary["site"]["compare"]
    base, hidden = comp["model"], next(v for k, v in comp.items() if k != "model")
    assert hidden["chi2"] < base["chi2"]  # the hidden effect explains the set better than the base model
    assert "peak_pressure_pa.tif" in sec.html and sec.summary["site"]["diagnosis"] is None


def test_the_summary_line_gives_each_metric_with_its_tolerance():
    """`pysph2d verify` prints this line; its help promises the tolerances beside the metrics."""
    line = _rung("ritter", failing=True).summary_line()
    assert line.startswith("ritter") and " FAIL " in line
    assert "L1_error=0.01 (<= 0.05)" in line and "front_spread=3.6 (<= 2, FAIL)" in line
    both = RungResult("r", "t", {"order": 1.9}, {"order": {"min": 1.5, "max": 2.5}})
    assert "order=1.9 (in [1.5, 2.5])" in both.summary_line() and " PASS " in both.summary_line()


def test_a_report_removes_the_files_of_an_earlier_one_that_it_did_not_write(tmp_path, monkeypatch, capsys):
    """A quick report over a full one left the full one's figures beside its page (unreferenced, stale). The
    files an earlier report wrote and this one did not are removed; files no report wrote stay."""
    monkeypatch.setattr(registry, "RUNGS", ("alpha",))
    monkeypatch.setattr(report, "SECTIONS", ())
    figure = ["old.png"]

    def rung(name: str, quick: bool, out_dir: Path) -> RungResult:
        (out_dir / figure[0]).write_bytes(b"png")
        return _rung(name, False)

    monkeypatch.setattr(registry, "run_rung", rung)
    (tmp_path / "bench.json").write_text("[]")  # make bench's, not the report's
    report.build_report(tmp_path)
    assert (tmp_path / "old.png").exists()
    figure[0] = "new.png"
    report.build_report(tmp_path)
    assert not (tmp_path / "old.png").exists() and (tmp_path / "new.png").exists()
    assert (tmp_path / "bench.json").exists() and (tmp_path / "index.html").exists()
    assert "removed the files of an earlier report that this one did not write (1: old.png)" in capsys.readouterr().out


def test_make_benchs_files_written_while_a_report_runs_stay_through_the_next_report(tmp_path, monkeypatch):
    """A file changed while a report ran was listed as the report's: make bench's bench.md, written meanwhile,
    was removed by the next report (its page names bench.json, never bench.md)."""
    monkeypatch.setattr(registry, "RUNGS", ("alpha",))
    monkeypatch.setattr(report, "SECTIONS", ())
    bench = [True]

    def rung(name: str, quick: bool, out_dir: Path) -> RungResult:
        if bench[0]:  # make bench, in another shell, writes its files into report/ meanwhile
            (out_dir / "bench.md").write_text("# make bench")
        return _rung(name, False)

    monkeypatch.setattr(registry, "run_rung", rung)
    report.build_report(tmp_path)
    bench[0] = False
    report.build_report(tmp_path)
    assert (tmp_path / "bench.md").exists()


def test_a_file_of_an_earlier_report_that_the_user_changed_since_is_kept_and_named(tmp_path, monkeypatch, capsys):
    """The next report removed every file the earlier one wrote and it did not, also one the user had edited or
    replaced since (their work lost). Only a file that still holds the bytes the report wrote (size and sha256
    in .report_files.json) is removed; one that differs, even at the same size, is kept and named."""
    monkeypatch.setattr(registry, "RUNGS", ("alpha",))
    monkeypatch.setattr(report, "SECTIONS", ())
    figures = ["as_written.png", "edited.png", "replaced.png"]

    def rung(name: str, quick: bool, out_dir: Path) -> RungResult:
        for f in figures:
            (out_dir / f).write_bytes(b"png of the report")
        return _rung(name, False)

    monkeypatch.setattr(registry, "run_rung", rung)
    report.build_report(tmp_path)
    (tmp_path / "edited.png").write_bytes(b"png the user annotated, longer")
    (tmp_path / "replaced.png").write_bytes(b"png of the usertoo")  # the same size, other bytes
    figures[:] = ["new.png"]
    capsys.readouterr()
    report.build_report(tmp_path)
    out = capsys.readouterr().out
    assert not (tmp_path / "as_written.png").exists() and (tmp_path / "new.png").exists()
    assert (tmp_path / "edited.png").read_bytes() == b"png the user annotated, longer"
    assert (tmp_path / "replaced.png").read_bytes() == b"png of the usertoo"
    assert "removed the files of an earlier report that this one did not write (1: as_written.png)" in out
    kept = "kept the files of an earlier report that are no longer as it wrote them (2: edited.png, replaced.png)"
    assert kept in out


def test_an_older_manifest_without_checksums_removes_nothing(tmp_path, monkeypatch):
    """A .report_files.json of an earlier version lists names only: what its files held is not known, so none
    is removed (a user's edit cannot be told from the report's bytes); the new manifest records each file's."""
    monkeypatch.setattr(registry, "RUNGS", ("alpha",))
    monkeypatch.setattr(report, "SECTIONS", ())
    monkeypatch.setattr(registry, "run_rung", lambda name, quick, out_dir: _rung(name, False))
    (tmp_path / "old.png").write_bytes(b"png")
    (tmp_path / report.MANIFEST).write_text(json.dumps(["old.png"]))
    report.build_report(tmp_path)
    assert (tmp_path / "old.png").exists()
    manifest = json.loads((tmp_path / report.MANIFEST).read_text())
    assert set(manifest) == {"index.html", "summary.json"} and len(manifest["index.html"]["sha256"]) == 64
