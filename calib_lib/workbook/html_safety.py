"""Make an exported page safe to open and complete offline.

``sanitise`` removes from a page (BeautifulSoup tree) everything that could run
code or load something from the network: script, iframe, object, embed, link,
base and form elements, ``meta http-equiv``, event-handler attributes (``on*``), ``javascript:``
and other non-local URLs in attributes and style sheets. Links (``a href``) to
web pages stay (following one is the reader's choice, not a load). The page's
own scripts are added after it.

``relative_paths`` rewrites absolute paths in the page's text that exist on
disk relative to the report's folder, with the run's staging folder read as
its final place.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

REMOVED = (
    "script",
    "iframe",
    "frame",
    "frameset",
    "object",
    "embed",
    "applet",
    "link",
    "base",
    "form",
    "noscript",
    "portal",
)
URL_ATTRIBUTES = (
    "href",
    "src",
    "srcset",
    "action",
    "formaction",
    "poster",
    "background",
    "xlink:href",
    "data",
    "ping",
    "cite",
    "longdesc",
    "manifest",
    "lowsrc",
)
LOCAL = re.compile(r"^(#|data:image/(png|jpeg|gif|webp|svg\+xml)[;,])", re.I)
WEB_LINK = re.compile(r"^(https?:|mailto:)", re.I)
SCHEME = re.compile(r"^\s*([a-z][a-z0-9+.-]*:|//|\\\\)", re.I)
CSS_URL = re.compile(r"@import|url\(\s*(?!['\"]?data:)[^)]*\)|expression\(", re.I)
ABSOLUTE = re.compile(r"(?<![\w.~/-])/(?:[\w.+@%-]+/)*[\w.+@%-]+")


def _allowed(tag: str, attribute: str, value: str) -> bool:
    value = value.strip()
    if LOCAL.match(value):
        return True
    if tag == "a" and attribute == "href" and WEB_LINK.match(value):
        return True
    return not SCHEME.match(value) and attribute not in ("srcset", "ping", "data")


def sanitise(soup) -> None:
    """Remove active content and network references from a parsed page, in place."""
    for element in soup.find_all(REMOVED):
        element.decompose()
    for element in soup.find_all("meta", attrs={"http-equiv": True}):  # refresh, cookies
        element.decompose()
    for style in soup.find_all("style"):
        style.string = CSS_URL.sub("none", style.get_text())
    for element in soup.find_all(True):
        for attribute in list(element.attrs):
            value = element.attrs[attribute]
            text = " ".join(value) if isinstance(value, list) else str(value)
            name = attribute.lower()
            if name.startswith("on") or (name == "style" and CSS_URL.search(text)):
                del element.attrs[attribute]
            elif name in URL_ATTRIBUTES and not _allowed(element.name, name, text):
                del element.attrs[attribute]


def relative_paths(soup, report_folder: Path, staging: Path | None = None) -> None:
    """Absolute paths in text that exist: relative to report_folder (staging read as it)."""
    report_folder = Path(report_folder)
    current = Path(staging) if staging else report_folder

    def replace(match: re.Match) -> str:
        text = match.group(0).rstrip(".")
        path = Path(text)
        if not path.exists():
            return match.group(0)
        if path.is_relative_to(current):
            path = report_folder / path.relative_to(current)
        relative = os.path.relpath(path, report_folder)
        return relative + match.group(0)[len(text) :]

    for node in soup.find_all(string=ABSOLUTE):
        if node.parent is not None and node.parent.name not in ("style", "script"):
            node.replace_with(ABSOLUTE.sub(replace, str(node)))
