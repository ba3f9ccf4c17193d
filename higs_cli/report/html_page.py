"""Self-contained HTML pages for the reports: one page frame, PNGs embedded so the file stands alone."""

from __future__ import annotations

import base64
from pathlib import Path


def embedded_images(images: list[Path]) -> list[str]:
    """One ``<h3>`` caption and an inline (base64) ``<img>`` per PNG, captioned by its file stem."""
    parts = []
    for p in images:
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        parts.append(f'<h3>{p.stem}</h3><img alt="{p.stem}" src="data:image/png;base64,{data}">')
    return parts


def page(title: str, body: list[str]) -> str:
    """The whole document: ``title`` (already plain text) and the body parts joined by newlines."""
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>" + title + "</title></head><body>"
            + "\n".join(body) + "</body></html>\n")
