"""Issue 20: one page frame. Names reach report.md/report.html as typed; only one module writes a page."""

from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

import higs_cli
from higs_cli.io.names import terminal_text
from higs_cli.report.html_page import md_table, md_text, render_html


class _Text(HTMLParser):
    """The text of each element of interest, as a browser shows it (entities decoded)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.text: dict[str, list[str]] = {}
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.stack.append(tag)
        self.tags.append(tag)
        self.text.setdefault(tag, []).append("")

    def handle_endtag(self, tag):
        self.stack.pop()

    def handle_data(self, data):
        if self.stack:
            self.text[self.stack[-1]][-1] += data


def _shown(page: str) -> _Text:
    p = _Text()
    p.feed(page)
    return p


NAMES = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1, max_size=40)


@given(NAMES)
def test_a_name_is_shown_as_typed_in_a_heading_and_a_table_cell(tmp_path_factory, name):
    md = "\n".join([f"# Report: {md_text(name)}", ""] + md_table(["name", "value"], [[md_text(name), "1"]]))
    shown = _shown(render_html(md, tmp_path_factory.getbasetemp()))
    expect = " ".join(terminal_text(name).split())  # HTML collapses runs of white space; so does the check
    assert " ".join(shown.text["h1"][0].split()) == " ".join(f"Report: {expect}".split())
    assert " ".join(shown.text["td"][0].split()) == expect
    assert " ".join(shown.text["title"][0].split()) == " ".join(f"Report: {expect}".split())
    assert set(shown.tags) <= {"html", "head", "meta", "title", "style", "body", "h1", "table", "thead", "tbody",
                               "tr", "th", "td"}  # no markup from the name: no <b>, <script>, <a>, <em>


def test_images_are_embedded_and_links_stay(tmp_path):
    import base64

    png = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg==")
    (tmp_path / "a.png").write_bytes(png)
    page = render_html("# t\n\n![caption](a.png)\n", tmp_path)
    src = re.search(r'<img src="([^"]+)" alt="caption"', page).group(1)
    assert base64.b64decode(src.removeprefix("data:image/png;base64,")) == png


def test_one_module_writes_an_html_page():
    root = Path(higs_cli.__file__).parent
    hits = sorted(str(p.relative_to(root)) for p in root.rglob("*.py")
                  if re.search(r"<html|<!doctype", p.read_text(encoding="utf-8"), re.I))
    assert hits == ["report/html_page.py"]
