"""docs/interfaces.md's command table ("CLI contract") and README's command block ("The
command line") say what the CLI's parsers take: the same subcommands, and for each the
same long options (``--help`` aside).  Positional arguments are not compared."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from piezo_openloop.cli.main import build_parser

REPO = Path(__file__).resolve().parents[1]
OPTION = re.compile(r"--[a-z][a-z0-9-]*")


def parser_options() -> dict[str, set[str]]:
    """{subcommand: its long options} from the CLI's own parsers."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {
        name: {o for a in p._actions for o in a.option_strings if o.startswith("--")} - {"--help"}
        for name, p in sub.choices.items()
    }


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start : end if end >= 0 else len(text)]


def interfaces_options() -> dict[str, set[str]]:
    """{command: options} from the table of docs/interfaces.md "CLI contract" (its
    arguments column; "run options" are the bullets of its **Run options** list)."""
    doc = (REPO / "docs" / "interfaces.md").read_text(encoding="utf-8")
    text = _section(doc, "## CLI contract")
    run_list = text[text.index("**Run options**") :]
    run_list = run_list[: run_list.index("\n\n**", 1)]
    run_opts = set(re.findall(r"^- `(--[a-z][a-z0-9-]*)", run_list, flags=re.M))
    out: dict[str, set[str]] = {}
    for line in text.splitlines():
        m = re.match(r"^\| `([a-z-]+)` \| (.*?) \| .* \|$", line)
        if not m:
            continue
        opts = set(OPTION.findall(m.group(2)))
        if "run options" in m.group(2):
            opts |= run_opts
        out.setdefault(m.group(1), set()).update(opts)
    return out


def readme_options() -> dict[str, set[str]]:
    """{command: options} from the indented block of README "The command line" (a line
    that starts with ``piezo-openloop CMD`` and the lines indented under it; comments
    after ``#`` left out)."""
    text = _section((REPO / "README.md").read_text(encoding="utf-8"), "## The command line")
    out: dict[str, set[str]] = {}
    command = None
    for line in text.splitlines()[1:]:
        if not line.startswith("    "):
            if line.strip():
                break  # the prose after the block
            continue
        code = line.split("#", 1)[0]
        m = re.match(r"^\s+piezo-openloop ([a-z-]+)", code)
        if m:
            command = m.group(1)
            out.setdefault(command, set())
        assert command is not None, line
        out[command].update(OPTION.findall(code))
    return out


@pytest.mark.parametrize("source", [interfaces_options, readme_options])
def test_documented_commands_and_options_are_the_parsers(source):
    documented, actual = source(), parser_options()
    assert sorted(documented) == sorted(actual)
    wrong = {
        name: {"missing": sorted(actual[name] - opts), "unknown": sorted(opts - actual[name])}
        for name, opts in documented.items()
        if opts != actual[name]
    }
    assert not wrong, wrong


def test_the_readers_find_the_tables():
    """The parsers above read something: every command, and options for most."""
    for source in (interfaces_options(), readme_options()):
        assert len(source) >= 10
        assert {"--data", "--out", "--option", "--plan"} <= source["identify"]
        assert "--bag" in source["run"] and "--storage" in source["simulate"]
