"""The demo's report as a reader gets it: valid HTML with every section, every figure an
embedded, decodable, non-blank PNG with a caption, no reference outside the file; rendered in
headless Chromium, no figure is blank, squashed or overlapping another element."""

import base64
import io
import re
from html.parser import HTMLParser

import numpy as np
import pytest
from PIL import Image

from pipeline.report import browser
from pipeline.report.campaign import SECTIONS

VOID = {"meta", "img", "br", "hr", "link", "input", "source"}


class Page(HTMLParser):
    """Sections, figures (image bytes and caption), tables and every URL-bearing attribute."""

    def __init__(self):
        super().__init__()
        self.stack, self.errors = [], []
        self.sections: dict[str, dict] = {}
        self.section = None
        self.figures: list[dict] = []
        self.urls: list[str] = []
        self.in_caption = False
        self.tables: dict[str, int] = {}
        self.rows_in_table = 0
        self.doctype = None

    def handle_decl(self, decl):
        self.doctype = decl

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag not in VOID:
            self.stack.append(tag)
        for k in ("src", "href", "action", "data"):
            if k in a:
                self.urls.append(a[k])
        if "style" in a:
            self.urls.extend(re.findall(r"url\(([^)]*)\)", a["style"]))
        if tag == "section":
            self.section = a["id"]
            self.sections[self.section] = {"figures": 0, "tables": 0, "rows": 0}
        elif tag == "figure":
            self.figures.append({"section": self.section, "png": None, "caption": "", "alt": ""})
        elif tag == "img":
            src = a.get("src", "")
            fig = self.figures[-1]
            fig["alt"] = a.get("alt", "")
            if src.startswith("data:image/png;base64,"):
                fig["png"] = base64.b64decode(src.split(",", 1)[1], validate=True)
        elif tag == "figcaption":
            self.in_caption = True
        elif tag == "table" and self.section:
            self.sections[self.section]["tables"] += 1
        elif tag == "tr" and self.section:
            self.sections[self.section]["rows"] += 1

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
            return
        self.stack.pop()
        if tag == "figure" and self.section:
            self.sections[self.section]["figures"] += 1
        if tag == "figcaption":
            self.in_caption = False
        if tag == "section":
            self.section = None

    def handle_data(self, data):
        if self.in_caption:
            self.figures[-1]["caption"] += data


@pytest.fixture(scope="module")
def page(small_demo):
    text = small_demo.report.read_text(encoding="utf-8")
    p = Page()
    p.feed(text)
    p.close()
    p.text = text
    return p


def test_report_is_valid_self_contained_html(page):
    assert page.doctype and page.doctype.lower() == "doctype html"
    assert not page.errors and not page.stack, (page.errors, page.stack)
    assert not re.search(r"https?://", page.text), "a network reference in the report"
    assert "//" not in "".join(u for u in page.urls if not u.startswith("data:"))
    for u in page.urls:
        assert u.startswith(("data:image/png;base64,", "#")), u[:60]


def test_every_section_is_there_with_its_content(page, small_demo):
    assert list(page.sections) == list(SECTIONS)
    s = page.sections
    assert s["qa"]["tables"] == 2 and s["qa"]["rows"] >= 4  # findings and files, with headers
    assert s["modes"]["figures"] == 2  # stabilization with spectrum, mode shapes
    assert s["beam"]["figures"] == 1  # the updating objective
    n_versions = sum(len(p["steps"]) for p in small_demo.summary["passages"])
    n_passages = len(small_demo.summary["passages"])
    # per version its record and residual with windows; per passage the ledger plot
    assert s["passages"]["figures"] == n_versions + n_passages
    assert s["passages"]["tables"] >= n_passages + n_versions  # ledger table + rankings
    assert s["sensitivity"]["figures"] == n_passages  # Sobol bars
    assert s["sensitivity"]["tables"] == n_passages  # identifiability verdicts
    assert s["velocity"]["figures"] >= 1
    for p in small_demo.summary["passages"]:
        assert f"Passage {p['passage']}" in page.text
        for st in p["steps"]:
            assert st["model_version"] in page.text
    assert "identifiable" in page.text and "Verdict: none" in page.text


def test_every_figure_is_a_non_blank_png_with_a_caption(page):
    assert page.figures
    for f in page.figures:
        assert f["png"], f"{f['alt']}: no embedded PNG"
        img = Image.open(io.BytesIO(f["png"]))
        img.verify()
        pixels = np.asarray(Image.open(io.BytesIO(f["png"])).convert("L"), dtype=float)
        assert min(pixels.shape) > 200, f["alt"]
        assert pixels.std() > 5, f"{f['alt']}: blank figure"
        assert (pixels < 128).mean() > 0.005, f"{f['alt']}: almost nothing drawn"
        assert len(f["caption"].split()) >= 15, f"{f['alt']}: caption too short"
        assert "look" in f["caption"].lower(), f"{f['alt']}: caption says not what to look at"


@pytest.mark.skipif(not browser.available(), reason=f"{browser.CHROMIUM} not installed")
def test_rendered_in_chromium_no_figure_blank_or_overlapping(page, small_demo, tmp_path):
    layout = browser.layout(small_demo.report)
    figs = [b for b in layout["boxes"] if b["kind"] == "figure"]
    assert len(figs) == len(page.figures)
    assert layout["width"] <= 1280, "the page scrolls sideways"
    shot = browser.screenshot(small_demo.report, tmp_path / "shot.png", height=layout["height"])
    assert browser.check_layout(layout["boxes"], shot) == []


def test_layout_check_finds_overlap_squash_and_blank(tmp_path):
    fig = {"kind": "figure", "x": 0, "y": 0, "w": 400, "h": 300, "img_x": 0, "img_y": 0}
    good = {**fig, "index": 0, "img_w": 400, "img_h": 280, "natural_w": 800, "natural_h": 560}
    below = {**good, "index": 1, "y": 310, "img_y": 310, "alt": "below"}
    assert browser.check_layout([good, below]) == []
    over = {**below, "y": 200, "img_y": 200, "alt": "over"}
    squashed = {**below, "img_h": 200, "alt": "squashed"}
    problems = browser.check_layout([good, over, squashed])
    assert any(p.problem == "overlaps over" for p in problems), problems
    assert any(p.figure == "squashed" and "aspect" in p.problem for p in problems), problems
    Image.new("L", (500, 700), 255).save(tmp_path / "white.png")
    blank = browser.check_layout([good], tmp_path / "white.png")
    assert [p.problem for p in blank] == ["blank in the screenshot"]


def test_report_command_rebuilds_it_from_the_store(small_demo, tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "again.html"
    args = [
        sys.executable,
        "-m",
        "ballast",
        "report",
        "demo-span",
        "--store",
        str(small_demo.store),
    ]
    r = subprocess.run(
        [*args, "--out", str(out), "--velocity-step", "50", "--json"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["report"] == str(out.resolve())
    p = Page()
    p.feed(out.read_text(encoding="utf-8"))
    assert list(p.sections) == list(SECTIONS) and all(f["png"] for f in p.figures)
    r = subprocess.run(
        [*args[:4], "no-such-campaign", *args[5:], "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "no-such-campaign" in r.stderr
