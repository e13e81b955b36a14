"""LaTeX to MathML at export time, so that a report shows its equations offline.

Browsers render MathML themselves (no MathJax, no network). ``protect``
replaces every equation of a notebook, in its Markdown cells (``$...$``,
``$$...$$``, outside code spans) and its ``text/latex`` outputs (notebook 00's
displays), by a placeholder that Markdown leaves alone; ``restore`` puts the
MathML (latex2mathml) in their place in the exported HTML's text, and the
equation's plain text (its symbols, no spaces) inside a tag: a heading's anchor
id and its link are made from the heading's text, and markup there would break
the tag.
"""

from __future__ import annotations

import html as html_text
import re
import secrets

from latex2mathml.converter import convert

CODE_SPAN = re.compile(r"(`+)(?:.+?)\1", re.S)
DISPLAY = re.compile(r"(?<!\\)\$\$(.+?)(?<!\\)\$\$", re.S)
INLINE = re.compile(r"(?<![\\$])\$(?!\$)(.+?)(?<![\\$])\$", re.S)
TAG = re.compile(r"<[^<>]*>")  # an HTML tag with its attributes


class Equations:
    """The equations taken out of one notebook, by placeholder."""

    def __init__(self):
        self.nonce = secrets.token_hex(8)
        self.mathml: dict[str, str] = {}

    def _placeholder(self, latex: str, display: bool) -> str:
        key = f"MATHML{self.nonce}N{len(self.mathml)}X"
        self.mathml[key] = convert(latex.strip(), display="block" if display else "inline")
        return key

    def markdown(self, source: str) -> str:
        """A Markdown cell's source with its equations replaced by placeholders."""
        parts, end = [], 0
        for span in CODE_SPAN.finditer(source):
            parts += [self._text(source[end : span.start()]), span.group(0)]
            end = span.end()
        return "".join([*parts, self._text(source[end:])])

    def _text(self, text: str) -> str:
        text = DISPLAY.sub(lambda m: self._placeholder(m.group(1), True), text)
        return INLINE.sub(lambda m: self._placeholder(m.group(1), False), text)

    def latex_output(self, latex: str) -> str:
        """HTML standing for a ``text/latex`` output (``$...$`` or ``$$...$$``)."""
        body = latex.strip()
        for delimiter in ("$$", "$"):
            if body.startswith(delimiter) and body.endswith(delimiter):
                body = body[len(delimiter) : -len(delimiter)]
                break
        return f'<div class="math-display">{self._placeholder(body, True)}</div>'

    def protect(self, notebook) -> None:
        """Replace the equations of a notebook (nbformat node, in place)."""
        for cell in notebook.cells:
            if cell.cell_type == "markdown":
                cell.source = self.markdown(cell.source)
            for output in cell.get("outputs", []):
                data = output.get("data", {})
                if "text/latex" in data:
                    output["data"] = {"text/html": self.latex_output(data["text/latex"])}

    def restore(self, html: str) -> str:
        """The exported HTML with MathML in place of the placeholders."""
        if not self.mathml:
            return html
        pattern = re.compile(f"MATHML{self.nonce}N\\d+X")

        def in_tag(tag: re.Match) -> str:
            return pattern.sub(lambda m: self.plain(m.group(0)), tag.group(0))

        html = TAG.sub(in_tag, html)
        return pattern.sub(lambda m: self.mathml.get(m.group(0), m.group(0)), html)

    def plain(self, key: str) -> str:
        """The placeholder's equation as plain text for an attribute: its symbols, without
        markup or spaces, quotes escaped (``\\Pi`` -> ``Π``, ``x^2`` -> ``x2``)."""
        if key not in self.mathml:
            return key
        text = html_text.unescape(TAG.sub("", self.mathml[key]))
        return html_text.escape("".join(text.split()), quote=True)
