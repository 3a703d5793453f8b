"""The ``results`` command: compute the figures, render, write ``docs/results.md``.

``piezo-openloop results --out docs/results.md [--quick]`` (``make results``).  ``--out``
is required: the command never overwrites the committed report unless asked to.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from piezo_openloop.workflows.results.figures import bimorph_results, cantilever_results
from piezo_openloop.workflows.results.report import render_markdown
from piezo_openloop.workflows.studies import shaper_robustness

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


DIAGNOSIS_CASES_PER_ROW = 30
DIAGNOSIS_SEED = 17
#: what test/diagnose/test_foreign_plants.py checks (a sample of 4 cases per row, seed
#: 2026): at least this many of 4 name the hidden effect first (``none``: nothing
#: named; the lag rows: either lag name), the k that the 30-case rate makes near certain
DIAGNOSIS_TESTED_CASES = 4
DIAGNOSIS_TESTED_HITS = {
    "none": 2,
    "creep": 2,
    "vibration": 4,
    "thermal_drift": 2,
    "saturation": 1,
    "time_delay": 1,
    "rate_dependence": 1,
}


def diagnosis_tested_bars() -> str:
    """The sentence that says what the tests check of the confusion matrix."""
    bars = ", ".join(f"{k} {v}" for k, v in DIAGNOSIS_TESTED_HITS.items())
    return (
        "Tested (test/diagnose/test_foreign_plants.py, "
        f"{DIAGNOSIS_TESTED_CASES} cases per row of another seed): at least k of "
        f"{DIAGNOSIS_TESTED_CASES} cases name the hidden effect first ({bars}; the lag "
        "rows: either lag name; `none`: nothing named), lower bars than the rates above; "
        "the other rows are not asserted.\n"
    )


def diagnosis_section(progress) -> str:
    """The discrepancy workflow on foreign plants (the confusion matrix over
    :data:`DIAGNOSIS_CASES_PER_ROW` random cases per row) and on the real records
    (:mod:`piezo_openloop.workflows.studies.diagnosis_matrix`, a few minutes)."""
    from piezo_openloop.workflows.studies import diagnosis_matrix

    figures = diagnosis_matrix.compute(DIAGNOSIS_CASES_PER_ROW, DIAGNOSIS_SEED, progress=progress)
    text = "## Diagnosis on plants it was not developed against\n\n"
    text += "`python -m piezo_openloop.workflows.studies.diagnosis_matrix`\n\n"
    text += diagnosis_matrix.render(figures)
    text += "\n" + diagnosis_tested_bars()
    real = Path(diagnosis_matrix.DEFAULT_REAL_DATA)
    if (real / "test.csv").is_file():
        text += "\n" + diagnosis_matrix.render_real(diagnosis_matrix.real_data(real))
        text += "\n" + YAN9A_UNITS + "\n"
    else:
        text += "\n" + missing_data_note(real)
    return text


#: what the yan9a "um" are (the data's README)
YAN9A_UNITS = (
    "Units of the real records: the yan9a displacement is the capacitive sensor's "
    "reading in its own units, mean-removed and multiplied by 1e-6 (the data's README), "
    'so its "um" above are sensor units x 1e-6, not micrometres; the % of stroke '
    "and the fits do not depend on the unit."
)


def missing_data_note(folder: Path) -> str:
    """The real-data paragraph when the measured records are absent: the report says so
    instead of leaving the section out."""
    return (
        f"Real records (yan9a/DiscreteBacklashOperator, MIT): **not measured in this "
        f"report**: the data was missing (no `{folder.name}/test.csv` at `{folder}`; "
        "`../shared/data/yan9a` beside the repository).\n"
    )


def shaper_robustness_figures() -> dict:
    """Residual vibration of ZV/ZVD with the mode detuned, both presets
    (:mod:`piezo_openloop.workflows.studies.shaper_robustness`, a few seconds)."""
    return shaper_robustness.compute()


def out_of_sample_section() -> str:
    """Compensation judged on trajectories, records and a plant not used to identify it,
    in-sample beside out-of-sample (:mod:`piezo_openloop.workflows.studies.out_of_sample`)."""
    from piezo_openloop.workflows.studies import out_of_sample

    heading, _, body = out_of_sample.render(out_of_sample.compute(quick=False)).partition("\n")
    return f"{heading}\n\n`python -m piezo_openloop.workflows.studies.out_of_sample`\n{body}"


IDENTIFICATION_CASES = 20
IDENTIFICATION_JOBS = 2


def identification_section(progress) -> str:
    """Identification judged on foreign actuators against the simple method (issue 23,
    :mod:`piezo_openloop.workflows.studies.identification_benchmark`, the report's seed)."""
    from piezo_openloop.workflows.studies import identification_benchmark as ib

    result = ib.compute(
        IDENTIFICATION_CASES, ib.REPORT_SEED, jobs=IDENTIFICATION_JOBS, progress=progress
    )
    heading, _, body = ib.render(result).partition("\n")
    command = (
        "`python -m piezo_openloop.workflows.studies.identification_benchmark "
        f"--cases {IDENTIFICATION_CASES} --seed {ib.REPORT_SEED} --jobs {IDENTIFICATION_JOBS}`"
    )
    return f"{heading}\n\n{command}\n{body}"


def generate(out: str | Path, quick: bool = False) -> Path:
    """Compute every figure and write the markdown report to ``out``, saying on stderr
    which stage runs and how long it has taken.

    ``quick``: short holds, fewer hold targets, no thesis and no diagnosis study (tests).
    """
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()

    def progress(stage: str) -> None:
        print(f"[{time.monotonic() - t0:7.1f} s] {stage}", file=sys.stderr, flush=True)

    progress("bimorph experiments")
    bimorph = bimorph_results(quick)
    progress("cantilever experiments")
    cantilever = cantilever_results(quick)
    progress("shaper robustness study")
    robustness = shaper_robustness_figures()
    studies = thesis = ""
    if not quick:
        progress("identification on foreign actuators (issue 23)")
        studies = identification_section(lambda s: progress(f"  {s}")) + "\n"
        progress("out-of-sample study")
        studies += out_of_sample_section() + "\n"
        progress("diagnosis study")
        studies += diagnosis_section(lambda s: progress(f"  {s}")) + "\n"
        progress("thesis PI study")
        thesis = thesis_section(path)
    # the studies before the thesis section, which closes the report
    text = render_markdown(bimorph, cantilever, studies + thesis, robustness)
    path.write_text(text, encoding="utf-8")
    progress(f"wrote {path}")
    return path


def register(parser: argparse.ArgumentParser) -> None:
    """CLI ``results --out docs/results.md [--quick]``."""
    parser.add_argument(
        "--out",
        required=True,
        help="markdown file to write (required: `make results` passes docs/results.md)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="short holds, fewer hold targets, no thesis study (tests)",
    )


def handler(args: argparse.Namespace) -> int:
    path = generate(args.out, quick=bool(args.quick))
    print(f"wrote {path}")
    return 0
