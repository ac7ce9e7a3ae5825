"""Draw docs/img/cs25_potato.png and docs/img/report_screenshot.png (needs matplotlib).

    python docs/img/make_report_images.py [CS25_RESULTS.h5]

Without an argument, runs decks/gta_cs25.yaml (-j 2) into a temporary file
first. Builds ``gustloads report`` of it, saves the root bending / torsion
potato, and renders the top of the HTML report into a PNG: headings,
paragraphs and tables as text, the embedded images decoded from the page
(no browser needed, and the picture shows exactly what the file holds).
"""

from __future__ import annotations

import base64
import io
import sys
import tempfile
import textwrap
from html.parser import HTMLParser
from pathlib import Path

HERE = Path(__file__).resolve().parent
DECK = HERE.parents[1] / "decks" / "gta_cs25.yaml"


class _Blocks(HTMLParser):
    """The page as a list of ("h1"|"h2"|"h3"|"p"|"table"|"img", content) blocks."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.blocks, self._text, self._tag, self._row, self._rows = [], [], None, None, None
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        if tag in ("style", "details", "title"):
            self._skip += 1
        elif tag in ("h1", "h2", "h3", "p"):
            self._tag, self._text = tag, []
        elif tag == "table":
            self._rows = []
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._text = []
        elif tag == "img":
            self.blocks.append(("img", dict(attrs)["src"]))

    def handle_endtag(self, tag):
        if tag in ("style", "details", "title"):
            self._skip -= 1
        elif tag in ("h1", "h2", "h3", "p") and self._tag == tag:
            self.blocks.append((tag, "".join(self._text).strip()))
            self._tag = None
        elif tag in ("td", "th") and self._row is not None:
            self._row.append("".join(self._text).strip())
        elif tag == "tr" and self._rows is not None:
            self._rows.append(self._row)
            self._row = None
        elif tag == "table":
            self.blocks.append(("table", self._rows))
            self._rows = None

    def handle_data(self, data):
        if not self._skip:
            self._text.append(data)


def render_page(html_text: str, out: Path, max_blocks: int = 14, width_px: int = 1100):
    """Render the first blocks of a report page to a PNG, top to bottom."""
    from matplotlib.figure import Figure
    from matplotlib.image import imread

    p = _Blocks()
    p.feed(html_text)
    blocks = []
    for kind, content in p.blocks:
        if kind == "table" and len(content) > 9:
            content = content[:9] + [["..."] + [""] * (len(content[0]) - 1)]
        blocks.append((kind, content))
        if kind == "img" or len(blocks) >= max_blocks:
            if sum(k == "img" for k, _ in blocks) >= 1 and len(blocks) >= max_blocks - 3:
                break
    dpi = 100
    # heights in pixels
    items, height = [], 20
    for kind, content in blocks:
        if kind == "img":
            img = imread(io.BytesIO(base64.b64decode(content.split(",", 1)[1])), format="png")
            scale = min(1.0, (width_px - 40) / img.shape[1])
            h = int(img.shape[0] * scale)
            items.append((kind, img, h))
        elif kind == "table":
            widths = [max(len(r[i]) if i < len(r) else 0 for r in content)
                      for i in range(len(content[0]))]
            lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in content]
            h = 15 * len(lines) + 12
            items.append((kind, lines, h))
        else:
            size = {"h1": 20, "h2": 16, "h3": 13, "p": 10}[kind]
            lines = textwrap.wrap(content, int(width_px / (size * 0.55))) or [""]
            h = int(size * 1.6 * len(lines)) + 8
            items.append((kind, (lines, size), h))
        height += h
    fig = Figure(figsize=(width_px / dpi, height / dpi), dpi=dpi, facecolor="white")
    y = height - 15
    for kind, content, h in items:
        if kind == "img":
            ax = fig.add_axes([20 / width_px, (y - h) / height, (width_px - 40) / width_px,
                               h / height])
            ax.imshow(content)
            ax.set_axis_off()
        elif kind == "table":
            fig.text(20 / width_px, y / height, "\n".join(content), family="monospace",
                     fontsize=7.5, va="top", linespacing=1.45,
                     bbox=dict(facecolor="#f7f7f7", edgecolor="#cccccc"))
        else:
            lines, size = content
            fig.text(20 / width_px, y / height, "\n".join(lines), fontsize=size, va="top",
                     weight="bold" if kind != "p" else "normal",
                     color="#222222" if kind != "p" else "#555555")
        y -= h
    fig.savefig(out, dpi=dpi)
    return out


def main(results: str | None = None) -> list[Path]:
    from gustloads.plots import plot_potato
    from gustloads.report import build_report

    with tempfile.TemporaryDirectory() as tmp:
        if results is None:
            from gustloads.cli import cli

            results = str(Path(tmp) / "cs25.h5")
            cli.main(["run", str(DECK), "-o", results, "-j", "2", "-q"], standalone_mode=False)
        page = Path(tmp) / "report.html"
        info = build_report(results, page)
        print(f"report built in {info.seconds:.1f} s, {info.n_images} images")
        # what `gustloads plot RESULTS --kind potato --output root_bending --output
        # root_torsion -o cs25_potato.png` writes
        plot_potato(results, HERE / "cs25_potato.png", outputs=["root_bending", "root_torsion"])
        render_page(page.read_text(), HERE / "report_screenshot.png")
    return [HERE / "cs25_potato.png", HERE / "report_screenshot.png"]


if __name__ == "__main__":
    for p in main(sys.argv[1] if len(sys.argv) > 1 else None):
        print(f"wrote {p}")
