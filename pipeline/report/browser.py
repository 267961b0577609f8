"""Look at a report the way a reader does: headless Chromium (Debian's ``chromium``) renders it,
dumps the layout of every figure, and takes a screenshot; :func:`check_layout` finds figures
that are blank, not decoded, squashed or overlapping.

Chromium runs with a fresh profile and everything that could reach the network switched off;
the report itself references nothing outside the file.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--virtual-time-budget=10000",
)

#: Appended to a copy of the page: on load, writes every figure's and table's box (page
#: coordinates, CSS pixels) into a ``<pre id="ballast-layout">`` that ``--dump-dom`` returns.
PROBE = """<script>
window.addEventListener("load", () => {
  const out = [];
  document.querySelectorAll("figure, table, h2, h3, p").forEach((el, i) => {
    const r = el.getBoundingClientRect();
    const img = el.tagName === "FIGURE" ? el.querySelector("img") : null;
    const box = {kind: el.tagName.toLowerCase(), index: i, x: r.left + scrollX,
                 y: r.top + scrollY, w: r.width, h: r.height};
    if (img) {
      const ri = img.getBoundingClientRect();
      Object.assign(box, {img_x: ri.left + scrollX, img_y: ri.top + scrollY, img_w: ri.width,
        img_h: ri.height, natural_w: img.naturalWidth, natural_h: img.naturalHeight,
        alt: img.alt});
    }
    out.push(box);
  });
  const pre = document.createElement("pre");
  pre.id = "ballast-layout";
  pre.textContent = JSON.stringify({boxes: out,
    height: document.documentElement.scrollHeight, width: document.documentElement.scrollWidth});
  document.body.appendChild(pre);
});
</script>"""


class BrowserError(RuntimeError):
    """Chromium is missing or failed."""


def available() -> bool:
    """Whether Debian's chromium is installed."""
    return Path(CHROMIUM).is_file()


def _run(args: list[str], timeout: float) -> subprocess.CompletedProcess:
    if not available():
        raise BrowserError(f"{CHROMIUM} not found: apt-get install chromium")
    profile = tempfile.mkdtemp(prefix="ballast-chromium-")
    try:
        r = subprocess.run(
            [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    if r.returncode != 0:
        raise BrowserError(f"chromium exited {r.returncode}: {r.stderr[-2000:]}")
    return r


def layout(html_path: str | Path, *, width: int = 1280, timeout: float = 120) -> dict:
    """The rendered layout of a page: ``{"boxes": [...], "height", "width"}`` in CSS pixels."""
    html_path = Path(html_path)
    text = html_path.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as tmp:
        probe = Path(tmp) / "probe.html"
        probe.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
        r = _run([f"--window-size={width},1000", "--dump-dom", probe.as_uri()], timeout)
    m = re.search(r'<pre id="ballast-layout">(.*?)</pre>', r.stdout, re.S)
    if m is None:
        raise BrowserError("the layout probe did not run (no ballast-layout in the DOM dump)")
    import html

    return json.loads(html.unescape(m.group(1)))


def screenshot(
    html_path: str | Path, png_path: str | Path, *, width: int = 1280, height: int = 2000
) -> Path:
    """A screenshot of the page's top ``height`` CSS pixels at ``width``."""
    png_path = Path(png_path).resolve()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    _run(
        [f"--window-size={width},{height}", f"--screenshot={png_path}", Path(html_path).as_uri()],
        120,
    )
    if not png_path.is_file():
        raise BrowserError(f"chromium wrote no screenshot at {png_path}")
    return png_path


@dataclass
class LayoutProblem:
    """A figure that a reader would not see properly."""

    figure: str
    problem: str


def _overlap(a: dict, b: dict) -> float:
    dx = min(a["x"] + a["w"], b["x"] + b["w"]) - max(a["x"], b["x"])
    dy = min(a["y"] + a["h"], b["y"] + b["h"]) - max(a["y"], b["y"])
    return max(dx, 0.0) * max(dy, 0.0)


def check_layout(
    boxes: list[dict], screenshot_png: str | Path | None = None, *, page_width: int = 1280
) -> list[LayoutProblem]:
    """Problems of the rendered figures: an image not decoded or of zero size, squashed (aspect
    ratio off by more than 2 %), wider than the page, overlapping another element, or blank in
    the screenshot (pixel standard deviation below 2 of 255 over its box)."""
    problems = []
    figs = [b for b in boxes if b["kind"] == "figure"]
    for f in figs:
        name = f.get("alt") or f"figure {f['index']}"
        if not f.get("natural_w") or not f.get("img_w") or not f.get("img_h"):
            problems.append(LayoutProblem(name, "image not decoded or of zero size"))
            continue
        ratio = (f["img_w"] / f["img_h"]) / (f["natural_w"] / f["natural_h"])
        if abs(ratio - 1) > 0.02:
            problems.append(LayoutProblem(name, f"aspect ratio distorted by {ratio:.3f}"))
        if f["img_x"] + f["img_w"] > page_width + 0.5:
            problems.append(LayoutProblem(name, "wider than the page"))
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            if "figure" not in (a["kind"], b["kind"]):
                continue
            if _overlap(a, b) > 1.0:
                names = [x.get("alt") or f"{x['kind']} {x['index']}" for x in (a, b)]
                problems.append(LayoutProblem(names[0], f"overlaps {names[1]}"))
    if screenshot_png is not None:
        from PIL import Image

        img = np.asarray(Image.open(screenshot_png).convert("L"), dtype=float)
        for f in figs:
            if not f.get("img_w"):
                continue
            y0, y1 = int(f["img_y"]), int(f["img_y"] + f["img_h"])
            x0, x1 = int(f["img_x"]), int(f["img_x"] + f["img_w"])
            if y1 > img.shape[0] or x1 > img.shape[1]:
                continue  # below the screenshot
            crop = img[y0 + 2 : y1 - 2, x0 + 2 : x1 - 2]
            if crop.size == 0 or crop.std() < 2.0:
                problems.append(LayoutProblem(f.get("alt") or "figure", "blank in the screenshot"))
    return problems
