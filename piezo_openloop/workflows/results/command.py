"""The ``results`` command: compute the figures, render, write ``docs/results.md``.

``piezo-openloop results --out docs/results.md [--quick]`` (``make results``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from piezo_openloop.workflows.results.figures import bimorph_results, cantilever_results
from piezo_openloop.workflows.results.report import render_markdown

PLOTS_DIR = "results"  # the thesis study's plots, beside the report (docs/results/)


def thesis_section(report_path: str | Path) -> str:
    """The thesis PI study (:mod:`piezo_openloop.workflows.studies.thesis_pi`, about 100 s).

    Its plots go to ``<report dir>/results/`` and are linked relative to the report.
    """
    from piezo_openloop.workflows.studies import thesis_pi

    result = thesis_pi.run_study()
    plot_dir = Path(report_path).parent / PLOTS_DIR
    plots = thesis_pi.write_plots(result, plot_dir)
    return thesis_pi.markdown_section(result.rows, [f"{PLOTS_DIR}/{p.name}" for p in plots])


def generate(out: str | Path, quick: bool = False) -> Path:
    """Compute every figure and write the markdown report to ``out``.

    ``quick``: short holds, fewer hold targets and no thesis study (tests).
    """
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    thesis = "" if quick else thesis_section(path)
    text = render_markdown(bimorph_results(quick), cantilever_results(quick), thesis)
    path.write_text(text, encoding="utf-8")
    return path


def register(parser: argparse.ArgumentParser) -> None:
    """CLI ``results --out docs/results.md [--quick]``."""
    parser.add_argument("--out", default="docs/results.md", help="markdown file to write")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="short holds, fewer hold targets, no thesis study (tests)",
    )


def handler(args: argparse.Namespace) -> int:
    path = generate(args.out, quick=bool(args.quick))
    print(f"wrote {path}")
    return 0
