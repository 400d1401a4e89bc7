"""Build-time tool: an FMU's documentation/index.html from its modelDescription.xml and README.

Usage::

    python documentation.py MODEL_DESCRIPTION.xml README.md OUTPUT.html
        [--section TITLE]... [--document PATH=TITLE]... [--link TARGET=HREF]...

Knows no particular model. The page holds:

- the interface facts of the model description (model name and identifier, FMI version, GUID or
  instantiationToken, version, licence) and a link to each ``--document`` (a file the archive
  holds in documentation/, PATH relative to it; the build passes the licence text and whatever
  else it packs there);
- the README's top (what comes before its first ``## `` heading) and the ``## `` sections named by
  ``--section``, in that order, rendered by markdown-it-py (CommonMark with GitHub's pipe
  tables; raw HTML is shown as text). A README section may hold parts for one FMI version only:
  a ``### FMI 2.0 ...`` or ``### FMI 3.0 ...`` heading and what follows it up to the next heading
  of that level or above appear only on the page of that version;
- the variable table: one row per variable of the model description, in its order.

Headings get GitHub's ids (so the README's own ``#fragment`` links work), made unique on the page.
A link stays a link only when it resolves on the page or in the archive: an http(s) URL, a
``#fragment`` of a heading on the page, a ``--document``, or a ``--link`` alias (a README link to
a repository file whose content the page holds, e.g. ``VARIABLES.md=#variable-table``). Any other
link becomes its text, so the page never points at a file the FMU does not hold.
"""

from __future__ import annotations

import argparse
import html
import re
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

try:
    from markdown_it import MarkdownIt
    from markdown_it.token import Token
except ImportError:  # the build checks this at configure time; a clear line if run by hand
    sys.exit("documentation.py needs markdown-it-py: pip install markdown-it-py")

STYLE = (
    "body { font-family: sans-serif; max-width: 60em; margin: 1em auto; padding: 0 1em; "
    "line-height: 1.45; }\n"
    """\
table { border-collapse: collapse; margin: 0.5em 0; }
th, td { border: 1px solid #bbb; padding: 0.15em 0.5em; vertical-align: top; }
th { background: #eee; }
code { font-family: monospace; }
pre { background: #f4f4f4; padding: 0.5em; overflow-x: auto; }
dl.facts dt { font-weight: bold; float: left; clear: left; width: 9em; }
dl.facts dd { margin-left: 10em; }
""")
EXTERNAL = ("http://", "https://", "mailto:")
VERSION_HEADING = re.compile(r"FMI ([23])\.0\b")


@dataclass(frozen=True)
class Variable:
    """One row of the variable table, as the model description states it."""

    vr: str
    name: str
    type: str
    causality: str
    variability: str
    initial: str
    unit: str
    min: str
    max: str
    start: str
    description: str


@dataclass(frozen=True)
class Interface:
    """What the page states of the model description."""

    fmi_version: str
    model_name: str
    model_identifier: str
    token_name: str
    token: str
    version: str
    license: str
    description: str
    variables: list[Variable]


def read_interface(path: Path) -> Interface:
    """Read the facts and the variables of a modelDescription.xml (FMI 2.0 or 3.0)."""
    root = ET.parse(path).getroot()
    fmi = root.get("fmiVersion", "")
    if fmi.startswith("2."):
        token_name, token = "GUID", root.get("guid", "")
    else:
        token_name, token = "instantiationToken", root.get("instantiationToken", "")
    cs = root.find("CoSimulation")
    variables = []
    model_variables = root.find("ModelVariables")
    for element in list(model_variables) if model_variables is not None else []:
        typed = element[0] if fmi.startswith("2.") else element
        unit = typed.get("unit", "")
        if typed.get("displayUnit"):
            unit += f" (display {typed.get('displayUnit')})"
        start = typed.get("start", "")
        if typed.tag == "String" and not fmi.startswith("2."):  # FMI 3.0: a <Start> element
            start_element = typed.find("Start")
            start = start_element.get("value", "") if start_element is not None else ""
        variables.append(Variable(
            vr=element.get("valueReference", ""), name=element.get("name", ""), type=typed.tag,
            causality=element.get("causality", "local"),
            variability=element.get("variability", "continuous"),
            initial=element.get("initial", ""), unit=unit, min=typed.get("min", ""),
            max=typed.get("max", ""), start=start,
            description=element.get("description", "")))
    return Interface(
        fmi_version=fmi, model_name=root.get("modelName", ""),
        model_identifier=cs.get("modelIdentifier", "") if cs is not None else "",
        token_name=token_name, token=token, version=root.get("version", ""),
        license=root.get("license", ""), description=root.get("description", ""),
        variables=variables)


def split_sections(markdown: str) -> tuple[str, dict[str, str]]:
    """Split a README into its top (before the first ``## `` heading) and ``## `` sections."""
    top: list[str] = []
    sections: dict[str, list[str]] = {}
    current = top
    fenced = False
    for line in markdown.splitlines(keepends=True):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        if not fenced and line.startswith("## "):
            current = sections.setdefault(line[3:].strip(), [])  # a title used twice: both parts
        current.append(line)
    return "".join(top), {title: "".join(lines) for title, lines in sections.items()}


def slug(text: str) -> str:
    """GitHub's heading id: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


class Page:
    """Renders Markdown parts onto one page with unique heading ids and checked links."""

    def __init__(self, fmi_major: str, documents: dict[str, str], aliases: dict[str, str]):
        self.md = MarkdownIt("commonmark", {"html": False}).enable("table")
        self.fmi_major = fmi_major
        self.documents = documents
        self.aliases = aliases
        self.ids: set[str] = set()
        self.parts: list[list[Token]] = []

    def unique_id(self, text: str) -> str:
        """Return the heading id of ``text``, numbered on if the page has it already."""
        base = slug(text) or "section"
        candidate, n = base, 0
        while candidate in self.ids:
            n += 1
            candidate = f"{base}-{n}"
        self.ids.add(candidate)
        return candidate

    def add_markdown(self, text: str) -> None:
        """Parse a Markdown part (this version's parts only) and give its headings ids."""
        tokens = self._for_this_version(self.md.parse(text))
        for i, token in enumerate(tokens):
            if token.type == "heading_open":
                token.attrSet("id", self.unique_id(tokens[i + 1].content))
        self.parts.append(tokens)

    def add_heading(self, text: str) -> str:
        """Reserve the id of a heading the tool writes itself and return it."""
        return self.unique_id(text)

    def _for_this_version(self, tokens: list[Token]) -> list[Token]:
        """Drop the ``### FMI x.0 ...`` parts of the other FMI version."""
        kept: list[Token] = []
        skip_level = 0  # while > 0: inside the other version's part, which a heading <= it ends
        for i, token in enumerate(tokens):
            if token.type == "heading_open":
                level = int(token.tag[1])
                if skip_level and level <= skip_level:
                    skip_level = 0
                match = VERSION_HEADING.match(tokens[i + 1].content) if level >= 3 else None
                if match and match.group(1) != self.fmi_major:
                    skip_level = level
            if not skip_level:
                kept.append(token)
        return kept

    def _resolve(self, href: str) -> str | None:
        if href.startswith(EXTERNAL):
            return href
        if href.startswith("#"):
            return href if href[1:] in self.ids else None
        path, _, fragment = href.partition("#")
        if path in self.aliases:
            return self.aliases[path]
        if path in self.documents:
            return href
        return None

    def render_parts(self) -> str:
        """Render every part, with each link resolved or turned into its text."""
        out = []
        for tokens in self.parts:
            for token in tokens:
                if token.type == "inline" and token.children:
                    token.children = self._checked_links(token.children)
            out.append(self.md.renderer.render(tokens, self.md.options, {}))
        return "".join(out)

    def _checked_links(self, children: list[Token]) -> list[Token]:
        kept: list[Token] = []
        dropped: list[bool] = []  # per open link: was it unwrapped
        for child in children:
            if child.type == "link_open":
                target = self._resolve(str(child.attrGet("href") or ""))
                dropped.append(target is None)
                if target is None:
                    continue
                child.attrSet("href", target)
            elif child.type == "link_close":
                if dropped.pop():
                    continue
            kept.append(child)
        return kept


def variable_table(interface: Interface) -> str:
    """Render the table of every variable of the model description, in its order."""
    def cell(text: str, right: bool = False) -> str:
        style = ' style="text-align:right"' if right else ""
        return f"<td{style}>{text}</td>"

    right = ' style="text-align:right"'
    head = (f"<tr><th{right}>vr</th><th>name</th><th>type</th><th>causality</th>"
            f"<th>variability</th><th>initial</th><th>unit</th><th{right}>min</th>"
            f"<th{right}>max</th><th{right}>start</th><th>description</th></tr>")
    rows = []
    for v in interface.variables:
        rows.append("<tr>" + cell(html.escape(v.vr), True)
                    + cell(f"<code>{html.escape(v.name)}</code>")
                    + cell(html.escape(v.type)) + cell(html.escape(v.causality))
                    + cell(html.escape(v.variability)) + cell(html.escape(v.initial))
                    + cell(html.escape(v.unit)) + cell(html.escape(v.min), True)
                    + cell(html.escape(v.max), True) + cell(html.escape(v.start), True)
                    + cell(html.escape(v.description)) + "</tr>\n")
    return (f'<table class="variables">\n<thead>{head}</thead>\n<tbody>\n' + "".join(rows)
            + "</tbody>\n</table>\n")


def facts(interface: Interface, documents: dict[str, str]) -> str:
    """Render the interface facts and the links to the documents."""
    e = html.escape
    identifier = f"<code>{e(interface.model_identifier)}</code>"
    items = [
        ("model", f"{e(interface.model_name)} (modelIdentifier {identifier})"),
        ("interface", f"FMI {e(interface.fmi_version)} Co-Simulation"),
        (interface.token_name, f"<code>{e(interface.token)}</code>"),
        ("version", e(interface.version)),
        ("licence", e(interface.license)),
        ("description", e(interface.description)),
    ]
    if documents:
        items.append(("documents", ", ".join(f'<a href="{e(path)}">{e(title)}</a>'
                                             for path, title in documents.items())))
    return ('<dl class="facts">\n' + "".join(f"<dt>{k}</dt><dd>{v}</dd>\n" for k, v in items)
            + "</dl>\n")


def pairs(values: list[str], option: str) -> dict[str, str]:
    """Parse repeated ``KEY=VALUE`` options (exit with a one-line error on a malformed one)."""
    out = {}
    for value in values:
        key, sep, rest = value.partition("=")
        if not sep or not key or not rest:
            sys.exit(f"documentation.py: {option} {value!r}: expected KEY=VALUE")
        out[key] = rest
    return out


def build_page(xml: Path, readme: Path, sections: list[str], documents: dict[str, str],
               aliases: dict[str, str]) -> str:
    """Return the complete page."""
    interface = read_interface(xml)
    top, by_title = split_sections(readme.read_text(encoding="utf-8"))
    missing = [s for s in sections if s not in by_title]
    if missing:
        raise SystemExit(f"documentation.py: {readme} has no section "
                         + ", ".join(f"'## {s}'" for s in missing))
    page = Page(interface.fmi_version[:1], documents, aliases)
    page.add_markdown(top)
    for title in sections:
        page.add_markdown(by_title[title])
    table_id = page.add_heading("Variable table")
    body = page.render_parts()
    body += (f'<h2 id="{table_id}">Variable table</h2>\n<p>Every variable of modelDescription.xml, '
             "in its order (value reference, name, type, causality, variability, initial, unit, "
             "declared min and max, start value, description).</p>\n")
    body += variable_table(interface)
    title = html.escape(interface.model_name)
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n<title>{title}'
            f"</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n"
            + facts(interface, documents) + body + "</body>\n</html>\n")


def main(argv: list[str] | None = None) -> None:
    """Run the tool (arguments as in the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model_description", type=Path)
    parser.add_argument("readme", type=Path)
    parser.add_argument("output", type=Path)
    parser.add_argument("--section", action="append", default=[], metavar="TITLE")
    parser.add_argument("--document", action="append", default=[], metavar="PATH=TITLE")
    parser.add_argument("--link", action="append", default=[], metavar="TARGET=HREF")
    args = parser.parse_args(argv)
    text = build_page(args.model_description, args.readme, args.section,
                      pairs(args.document, "--document"), pairs(args.link, "--link"))
    args.output.write_text(text, encoding="utf-8", newline="\n")


if __name__ == "__main__":
    main()
