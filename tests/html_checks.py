"""Checks of an HTML page for injected markup, shared by the report tests (unit and e2e)."""

import re
from pathlib import Path

from bs4 import BeautifulSoup

JOINT_FILE = "joints<img src=x onerror=alert('XSS-f1')>.csv"


TEXT_CONTAINERS = {"p", "td", "th", "pre", "code", "li", "title", "strong", "span", "div"}


def page_of(path) -> BeautifulSoup:
    return BeautifulSoup(Path(path).read_text(encoding="utf-8"), "html.parser")


def assert_no_injection(soup: BeautifulSoup) -> None:
    """The XSS marker only as text inside plain text containers, never in markup."""
    for element in soup.find_all(True):
        for name, value in element.attrs.items():
            text = " ".join(value) if isinstance(value, list) else str(value)
            assert "XSS-" not in text, (element.name, name, text)
            assert not name.lower().startswith("on"), (element.name, name)
        assert not (element.name in ("a", "img", "iframe", "b", "i") and "XSS-" in element.text)
    for node in soup.find_all(string=re.compile("XSS-")):
        assert node.parent.name in TEXT_CONTAINERS, (node.parent.name, str(node)[:80])
