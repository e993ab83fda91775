"""MkDocs hook: pages generated from the code, so that they cannot drift from it.

- ``<!-- cli-reference -->`` in a page becomes the reference of every ``warpcam`` command, walked from the
  argparse definitions (:func:`warpcam.cli.build_parser` and its subparsers; ``compare`` has its own parser,
  :func:`warpcam.compare.cli.build_parser`).
- ``<!-- module-tree -->`` becomes the package tree, one line per module: the first sentence of its docstring.
- Pages of ``docs/`` that ``mkdocs.yml`` does not list join the end of its Guide section (:func:`on_config`).
- ``benchmarks/results/throughput.png`` (drawn by ``benchmarks/plot.py``) is published as ``results/throughput.png``
  without a copy in ``docs/``.
- ``<!-- api: warpcam.X -->`` becomes one mkdocstrings ``:::`` block per public module of the package
  ``warpcam.X`` (every ``.py`` file and subpackage not starting with ``_``, found on disk), after the package's
  own docstring.
"""

from __future__ import annotations

import argparse
import ast
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
_API = re.compile(r"<!-- api: (warpcam(?:\.\w+)*) -->")


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _option_rows(parser: argparse.ArgumentParser) -> list[str]:
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            name = ", ".join(f"`{s}`" for s in action.option_strings)
            if action.nargs != 0:
                metavar = action.metavar or (("{" + ",".join(map(str, action.choices)) + "}") if action.choices
                                             else action.dest.upper())
                name += f" `{metavar}`"
        else:
            name = f"`{action.metavar or action.dest}`"
        if action.required or not action.option_strings:
            default = "required"
        elif action.nargs == 0:
            default = ""
        elif action.default is None:
            default = "—"
        else:
            default = f"`{action.default}`"
        help_text = formatter._expand_help(action) if action.help else ""
        rows.append(f"| {name} | {_cell(default)} | {_cell(help_text)} |")
    return rows


def _parser_section(name: str, parser: argparse.ArgumentParser, summary: str | None) -> list[str]:
    out = [f"## `{name}`", ""]
    if summary:
        out += [summary[0].upper() + summary[1:] + ("" if summary.endswith(".") else "."), ""]
    usage = " ".join(parser.format_usage().split())
    out += ["```", usage.removeprefix("usage: "), "```", ""]
    rows = _option_rows(parser)
    if rows:
        out += ["| argument | default | meaning |", "| --- | --- | --- |", *rows, ""]
    return out


def cli_reference() -> str:
    """Markdown reference of ``warpcam`` and each of its commands, from the argparse definitions."""
    sys.path.insert(0, str(REPO))
    from warpcam.cli import build_parser
    from warpcam.compare.cli import build_parser as build_compare_parser

    root = build_parser()
    sub = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction))
    helps = {choice.dest: choice.help for choice in sub._choices_actions}
    out = ["```", " ".join(root.format_usage().split()).removeprefix("usage: "), "```", ""]
    out += ["| command | does |", "| --- | --- |"]
    out += [f"| [`{name}`](#warpcam-{name}) | {_cell(helps.get(name) or '')} |" for name in sub.choices]
    out.append("")
    for name, parser in sub.choices.items():
        if name == "compare":  # a placeholder in the main parser; the real one lives in warpcam.compare.cli
            parser = build_compare_parser()
        out += _parser_section(f"warpcam {name}", parser, helps.get(name))
    return "\n".join(out)


def api_reference(package: str) -> str:
    """``:::`` blocks for ``package`` and each of its public modules, in file order."""
    root = REPO.joinpath(*package.split("."))
    if not (root / "__init__.py").is_file():
        raise FileNotFoundError(f"api marker names {package}, which is not a package under {REPO}")
    modules = sorted(p.stem for p in root.glob("*.py") if not p.stem.startswith("_"))
    modules += sorted(p.name for p in root.iterdir() if p.is_dir() and (p / "__init__.py").is_file()
                      and not p.name.startswith("_"))
    blocks = [f"::: {package}\n    options:\n      members: false\n      show_root_heading: false\n"]
    blocks += [f"::: {package}.{m}\n    options:\n      heading_level: 2\n" for m in modules]
    return "\n".join(blocks)


def _summary(path: Path) -> str:
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    first = " ".join(doc.split("\n\n")[0].split())
    match = re.match(r"(.+?\.)(\s|$)", first)
    return (match.group(1) if match else first).rstrip(".")


def module_tree(package: str = "warpcam") -> str:
    """The package's modules and subpackages, one line each with the first sentence of the docstring."""
    lines = []

    def walk(folder: Path, depth: int) -> None:
        lines.append(f"{'  ' * depth}{folder.name + '/':<{26 - 2 * depth}}{_summary(folder / '__init__.py')}")
        for path in sorted(folder.glob("*.py")):
            if not path.stem.startswith("_"):
                lines.append(f"{'  ' * (depth + 1)}{path.name:<{24 - 2 * depth}}{_summary(path)}")
        for sub in sorted(p for p in folder.iterdir() if (p / "__init__.py").is_file()):
            walk(sub, depth + 1)

    walk(REPO / package, 0)
    return "```\n" + "\n".join(lines) + "\n```"


def on_page_markdown(markdown: str, page, config, files) -> str:
    if "<!-- module-tree -->" in markdown:
        markdown = markdown.replace("<!-- module-tree -->", module_tree())
    if "<!-- cli-reference -->" in markdown:
        markdown = markdown.replace("<!-- cli-reference -->", cli_reference())
    return _API.sub(lambda m: api_reference(m.group(1)), markdown)


def on_files(files, config):
    from mkdocs.structure.files import File

    files.append(File("results/throughput.png", src_dir=str(REPO / "benchmarks"), dest_dir=config["site_dir"],
                      use_directory_urls=config["use_directory_urls"]))
    return files


def _listed(nav) -> set[str]:
    out = set()
    for entry in nav:
        for value in (entry.values() if isinstance(entry, dict) else [entry]):
            out |= _listed(value) if isinstance(value, list) else {value}
    return out


def on_config(config):
    """Pages in ``docs/`` that ``mkdocs.yml``'s nav does not list join the end of its Guide section, titled by
    their first heading, so a page added beside the others is published (and the strict build does not fail)."""
    guide = next(entry["Guide"] for entry in config["nav"] if isinstance(entry, dict) and "Guide" in entry)
    listed = _listed(config["nav"])
    for page in sorted(Path(config["docs_dir"]).glob("*.md")):
        if page.name not in listed:
            heading = next((line[2:].strip() for line in page.read_text(encoding="utf-8").splitlines()
                            if line.startswith("# ")), page.stem)
            guide.append({heading: page.name})
    return config
