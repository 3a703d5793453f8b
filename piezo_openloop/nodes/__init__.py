"""The rclpy nodes (one executable each; see piezo_openloop/__init__.py for the layers).

Every node runs one sample stream on one thread: OpenBLAS worker threads would only
compete with the other nodes for the cores (they spin after each threaded call, and a
block's matrix products, core/block_lti.py, gain nothing from them), so a node process
uses one BLAS thread unless the user chose otherwise.  Set here, before numpy is first
imported by any node module.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
