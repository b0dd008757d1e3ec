"""The reports a reviewer reads: they open with the verdict matrix, keep their prose short, and
print no number in exponent notation nor a ratio to a value that is zero within the noise.

Built from synthetic result rows (report_synthetic.py), in the shapes `compare` and `campaign`
store; the browser test opens them in headless Chromium.
"""

from __future__ import annotations

import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import pytest
from report_synthetic import build_compare, campaign_frame

# building the two reports (figures, bootstrap intervals) takes more than a few seconds
pytestmark = pytest.mark.slow

PROSE_WORDS = 300
VIEWPORT = {"width": 1400, "height": 1000}


@pytest.fixture(scope="module")
def compare_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cmp")
    build_compare(out)
    return out


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory) -> Path:
    from shaketable.report.campaign import write_campaign_report

    out = tmp_path_factory.mktemp("camp")
    df, configs = campaign_frame()
    write_campaign_report(df, configs, out, title="shaketable campaign",
                          description=["Records: a synthetic suite."])
    return out


@pytest.fixture(params=["compare", "campaign"])
def report(request, compare_dir, campaign_dir) -> Path:
    return (compare_dir if request.param == "compare" else campaign_dir) / "report.html"


class _Page(HTMLParser):
    """The page's text outside tables and the appendix (<details>), each table's cells, and
    the order of the first table's class."""

    def __init__(self) -> None:
        super().__init__()
        self.depth = {"table": 0, "details": 0, "style": 0, "title": 0}
        self.prose: list[str] = []
        self.cells: list[str] = []
        self.cell: list[str] | None = None
        self.tables: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag in self.depth:
            self.depth[tag] += 1
        if tag == "table":
            self.tables.append(dict(attrs).get("class", ""))
        if tag in ("td", "th"):
            self.cell = []

    def handle_endtag(self, tag):
        if tag in self.depth:
            self.depth[tag] -= 1
        if tag in ("td", "th") and self.cell is not None:
            self.cells.append("".join(self.cell))
            self.cell = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell.append(data)
        if not any(self.depth.values()):
            self.prose.append(data)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text())
    return page


def test_the_report_opens_with_the_verdict_matrix(report):
    page = _parse(report)
    assert page.tables and page.tables[0] == "verdict"
    md = report.with_suffix(".md").read_text()
    first_table = next(line for line in md.splitlines() if line.startswith("|"))
    assert first_table.startswith("| case | displacement RMSE |")
    # before the matrix: the title, one line of setup and the matrix's heading
    assert len(md[:md.index(first_table)].split()) < 60


def test_prose_outside_tables_and_appendix_is_short(report):
    words = re.findall(r"[\w.+-]+", " ".join(_parse(report).prose))
    assert 30 < len(words) < PROSE_WORDS, len(words)


# a number in exponent notation: 1e+06, 3.9e-30, 2.67E6
EXPONENT = re.compile(r"\d(?:\.\d*)?[eE]([+-]?\d+)")
PERCENT = re.compile(r"([+-]?\d+(?:\.\d+)?) ?%")


def test_no_cell_prints_an_exponent_or_a_ratio_to_zero(report):
    cells = _parse(report).cells
    assert cells
    for cell in cells:
        assert not re.fullmatch(r":?-{3,}:?", cell.strip()), "a Markdown rule shown as a row"
        for exp in EXPONENT.findall(cell):
            assert abs(int(exp)) <= 3, cell
        # a change relative to a value near zero is what prints millions of per cent
        for pct in PERCENT.findall(cell):
            assert abs(float(pct)) < 1e4, cell


def test_a_part_below_the_noise_is_said_so(compare_dir):
    md = (compare_dir / "report.md").read_text()
    # SMC-SIGN's part above 25 Hz is 3.9e-30 N m in the synthetic rows: printed as below a
    # thousandth, and the change relative to the SMC's part (1e-9 N m) is n/a
    row = next(line for line in md.splitlines() if line.startswith("| SMC-SIGN+AUKF |"))
    assert "<0.001" in row and "n/a: SMC+AUKF's part above 25 Hz is below the noise" in row
    fsmc = next(line for line in md.splitlines() if line.startswith("| FSMC+AUKF |")
                and line.count("|") == 8)  # Table 6's row
    assert "below the noise" in fsmc
    # the record shown by its name, never by the path of the machine that ran it
    assert "/abs/path" not in md.split("<details>")[0]


def test_matrix_cells_and_tables_point(compare_dir):
    md = (compare_dir / "report.md").read_text()
    kobe = next(line for line in md.splitlines() if line.startswith("| kobe, bare |"))
    cells = [c.strip() for c in kobe.strip("|").split("|")]
    # the synthetic FSMC+AUKF has 0.4 x PID's displacement error and the same raw acceleration
    assert cells[1].startswith("✓ agrees: -") and cells[4].startswith("~ not resolved")
    assert "vs SMC+AUKF" in cells[6]
    table4 = md.split("## Table 4")[1].split("## Table 5")[0]
    best = next(line for line in table4.splitlines() if line.startswith("| kobe | TVC + iter"))
    assert "**" in best and "†" in best  # lowest errors, resolved against PID
    pid = next(line for line in table4.splitlines() if line.startswith("| kobe | PID |"))
    assert "†" not in pid  # the baseline is not marked against itself


@pytest.mark.browser
def test_the_verdict_is_visible_without_scrolling(compare_dir, campaign_dir):
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("install chromium: apt-get install chromium")
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright (pip) is needed for the browser tests")
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium,
                                     args=["--headless", "--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page(viewport=VIEWPORT)
            for folder in (compare_dir, campaign_dir):
                page.goto((folder / "report.html").as_uri())
                box = page.locator("table.verdict").bounding_box()
                assert box is not None and box["y"] >= 0
                assert box["y"] + box["height"] <= VIEWPORT["height"], box
                assert box["x"] + box["width"] <= VIEWPORT["width"], box
                # the appendix is closed: its tables are not shown until it is opened
                assert not page.locator("details table").first.is_visible()
        finally:
            browser.close()
