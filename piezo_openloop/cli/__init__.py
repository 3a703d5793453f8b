"""The ``piezo-openloop`` user command (see piezo_openloop/__init__.py for the layers).

Its fits and simulations are small, sequential numpy work: OpenBLAS worker threads gain
nothing there and, spinning after each threaded call, take the second core from the
node processes and from themselves on a loaded machine (4.5x the CPU time of an
identification fit measured at load 10, ``benchmarks/bench_blas_threads.py``).  So the
command uses one BLAS thread unless the user chose otherwise; set here, before numpy is
first imported.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
