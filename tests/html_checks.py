"""Checks of an HTML page for injected markup, shared by the report tests (unit and e2e)."""

import re
from pathlib import Path

import pytest
from bs4 import BeautifulSoup

CHROMIUM = Path("/usr/bin/chromium")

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


def browse(report: Path, screenshot: Path) -> dict:
    """Open report.html in headless Chromium with every non-file request aborted."""
    from playwright.sync_api import sync_playwright

    if not CHROMIUM.is_file():
        pytest.fail(f"{CHROMIUM} missing: apt-get install -y chromium (.ci/run does)")
    args = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
    ]
    seen = {"blocked": [], "dialogs": [], "errors": []}

    def route(r):
        if r.request.url.startswith(("file:", "data:")):
            r.continue_()
        else:
            seen["blocked"].append(r.request.url)
            r.abort()

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=args)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1000})
            page.route("**/*", route)
            page.on("dialog", lambda d: (seen["dialogs"].append(d.message), d.dismiss()))
            page.on("pageerror", lambda e: seen["errors"].append(str(e)))
            page.goto(report.as_uri(), wait_until="load", timeout=120_000)
            page.wait_for_selector("#summary .js-plotly-plot .main-svg", timeout=60_000)
            seen["text"] = page.evaluate("document.body.innerText")
            seen["images"] = page.evaluate(
                "[...document.images].map(i => [i.complete, i.naturalWidth])"
            )
            seen["math"] = page.evaluate(
                "[...document.querySelectorAll('math')].map(m => m.getBoundingClientRect().width)"
            )
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            page.locator("#summary").screenshot(path=str(screenshot))
        finally:
            browser.close()
    return seen
