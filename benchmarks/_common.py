"""What every benchmark script shares: where the test meshes are, and which machine ran it.

Benchmarks are run as ``python benchmarks/NAME.py``, so this module is importable as ``_common``.
"""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MESHES = ROOT.parent / "shared" / "meshes"
DOC = ROOT / "docs" / "benchmarks.md"


def cpu_model() -> str:
    """The CPU model name from ``lscpu`` (or the platform's processor string)."""
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
    except OSError:
        text = ""
    for line in text.splitlines():
        if line.strip().startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown CPU"


def write_section(doc_path, section_title: str, text: str) -> None:
    """Put ``text`` into the Markdown file ``doc_path`` as the section ``section_title`` (one write).

    ``section_title`` is the whole heading line (e.g. ``"## Compression"``); ``text`` is the section,
    with or without that heading (it is added when missing). A section already there — from its heading
    line to the next ``## `` heading or the end of the file — is replaced in place; otherwise the
    section is appended at the end. Other sections are kept as they are.
    """
    path = Path(doc_path)
    title = section_title.strip()
    body = text.strip("\n")
    if not body.startswith(title):
        body = f"{title}\n\n{body}"
    body += "\n"
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    lines = old.splitlines(keepends=True)
    start = next((i for i, line in enumerate(lines) if line.rstrip("\r\n").rstrip() == title), None)
    if start is None:
        head = old.rstrip("\n")
        new = (head + "\n\n" if head else "") + body
    else:
        end = next((j for j in range(start + 1, len(lines)) if lines[j].startswith("## ")), len(lines))
        head = "".join(lines[:start]).rstrip("\n")
        rest = "".join(lines[end:]).lstrip("\n")
        new = (head + "\n\n" if head else "") + body + ("\n" + rest if rest else "")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(new, encoding="utf-8")


def publish_section(markdown, section_title: str, text: str, log=print) -> None:
    """Print the Markdown ``text`` and, when ``markdown`` (a path, relative to the working directory)
    is given, write it as the section ``section_title`` of that file."""
    log("\n" + "=" * 100 + "\nMarkdown section:\n")
    log(text)
    if markdown:
        path = Path(markdown)
        if not path.is_absolute():
            path = Path.cwd() / path
        write_section(path, section_title, text)
        log(f"wrote the section {section_title!r} of {path}")


def plain_table(header, rows) -> str:
    """An aligned text table for the terminal (cells shown with ``str``)."""
    rows = list(rows)
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    out = ["  ".join(str(c).ljust(w) for c, w in zip(header, widths)), "  ".join("-" * w for w in widths)]
    out += ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def md_table(header, rows) -> str:
    """A GitHub Markdown table (cells shown with ``str``)."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)
