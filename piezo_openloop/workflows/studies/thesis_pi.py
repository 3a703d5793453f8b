"""The thesis's PI baseline side by side with the open-loop chain (issue 8), offline.

Plants: the thesis presets ``thesis_phs`` (port-Hamiltonian, two hysterons) and
``thesis_bw`` (Bouc-Wen), 10 kHz, +-150 V drive (config/closed_loop_pi.yaml).  Systems:

- ``open_loop``: uncompensated, V = r / k_static with the identified static gain (m/V);
- ``chain``: the open-loop chain (input shaper, creep compensator, PI hysteresis
  inverse) identified from the paper experiments on the same preset
  (:func:`piezo_openloop.workflows.experiments.identification_runs`, another noise seed);
- ``pi1``: PI design 1 (thesis eq. 3.14, reduced PHS model), no feedforward;
- ``pi2``: PI design 2 (eq. 3.16, step-identified model), with the feedforward
  V* = (k/alpha) r (eq. 3.28) on sines only, as the thesis tested it;
- ``pi2_noff``: PI design 2 without feedforward (to separate the two effects).

The PI loops are closed sample by sample (:func:`piezo_openloop.graph.closed_loop.simulate_pi_run`:
generator -> PI -> driver -> plant, the measurement of sample k-1 used at sample k, as
in a sampled loop).  Cases (thesis s.4.2): steps of 30/70/110 um, sines 0..110 um at 1,
50, 100 Hz and 0..15 um at 150 Hz.  Figures (docs/models.md s.6, core.metrics): overshoot %,
2 % settling time, final error, tracking error (max |y - r|, rms, % of the stroke) and
fit % of y to r.  Sines are scored after the first period.

Modules: :mod:`.thesis_pi_study` (the cases, the runs, their figures, the study),
:mod:`.thesis_pi_render` (table, winners, plots, markdown); this one: the
``piezo-openloop thesis-pi`` command (``register``, ``handler``).  It re-exports the
others' names.
"""

from __future__ import annotations

import argparse
from pathlib import Path

# the names that moved to the sibling modules stay importable from here
from .thesis_pi_render import format_table, markdown_section, winners, write_plots
from .thesis_pi_study import COLUMNS as COLUMNS
from .thesis_pi_study import CONFIG as CONFIG
from .thesis_pi_study import MODEL_SYSTEMS as MODEL_SYSTEMS
from .thesis_pi_study import PRESETS, SYSTEMS, run_study
from .thesis_pi_study import SINES as SINES
from .thesis_pi_study import STEP_AMPLITUDES_M as STEP_AMPLITUDES_M
from .thesis_pi_study import STEP_START_S as STEP_START_S
from .thesis_pi_study import Case as Case
from .thesis_pi_study import StudyResult as StudyResult
from .thesis_pi_study import case_metrics as case_metrics
from .thesis_pi_study import find_row as find_row
from .thesis_pi_study import identify_preset as identify_preset
from .thesis_pi_study import pi_gains as pi_gains
from .thesis_pi_study import run_case as run_case
from .thesis_pi_study import thesis_cases as thesis_cases


def register(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``piezo-openloop thesis-pi``."""
    parser.add_argument("--out", metavar="DIR", help="write the plots and thesis_pi.md here")
    parser.add_argument(
        "--presets",
        default=",".join(PRESETS),
        help=f"comma-separated plant presets (default: {','.join(PRESETS)})",
    )
    parser.add_argument(
        "--systems",
        default=",".join(SYSTEMS),
        help=f"comma-separated systems (default: {','.join(SYSTEMS)})",
    )


def handler(args: argparse.Namespace) -> int:
    """Run the study, print the table; with --out also the plots and the markdown."""
    from piezo_openloop.errors import CommandError

    presets = [p.strip() for p in args.presets.split(",") if p.strip()]
    systems = [s.strip() for s in args.systems.split(",") if s.strip()]
    bad = [s for s in systems if s not in SYSTEMS]
    if bad or not systems:
        raise CommandError(f"--systems: unknown system(s) {bad}; known: {', '.join(SYSTEMS)}")
    result = run_study(presets, systems, progress=True)
    print(format_table(result.rows))
    print("\n".join(winners(result.rows)).replace("**", ""))
    if args.out:
        out = Path(args.out)
        plots = write_plots(result, out)
        md = out / "thesis_pi.md"
        md.write_text(markdown_section(result.rows, [p.name for p in plots]), encoding="utf-8")
        for p in [*plots, md]:
            print(f"wrote {p}")
    return 0
