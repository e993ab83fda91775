"""Griffe extension: the reStructuredText bits of warpcam's numpydoc docstrings, as Markdown for the site.

- ``.. math::`` blocks (and the continuation lines indented under them) become ``$$ … $$`` display math
  (rendered by arithmatex + MathJax);
- Sphinx roles (:func:, :class:, :mod:, :data:, :attr:, :meth:, :obj:) become inline code, with ``~``
  keeping the last component as Sphinx does;
- ````literal```` becomes ```literal```.

The docstrings themselves stay numpydoc/RST (they are read in editors and ``help()`` too).
"""

from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:func|class|mod|data|attr|meth|obj|exc):`(~?)([^`]+)`")
_LITERAL = re.compile(r"``([^`]+?)``")


def _role(match: re.Match) -> str:
    short, target = match.groups()
    return f"`{target.rsplit('.', 1)[-1] if short else target}`"


def _math(text: str) -> str:
    out, lines, i = [], text.split("\n"), 0
    while i < len(lines):
        line = lines[i]
        m = re.match(r"^(\s*)\.\. math::\s*(.*)$", line)
        if not m:
            out.append(line)
            i += 1
            continue
        indent, body = m.group(1), [m.group(2)] if m.group(2).strip() else []
        i += 1
        while i < len(lines) and (not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > len(indent)):
            if lines[i].strip():
                body.append(lines[i].strip())
            elif body:
                break
            i += 1
        out += [f"{indent}$$", *(indent + b for b in body), f"{indent}$$"]
    return "\n".join(out)


def markdown_from_rst(text: str) -> str:
    """The docstring ``text`` with math blocks, roles and double-backquote literals turned into Markdown."""
    return _LITERAL.sub(r"`\1`", _ROLE.sub(_role, _math(text)))


class RstToMarkdown(griffe.Extension):
    """Rewrite each object's docstring with :func:`markdown_from_rst` as it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown_from_rst(obj.docstring.value)
