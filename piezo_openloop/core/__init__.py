"""Compensators, models and metrics: numpy and scipy only, no ROS.

scipy's subpackages (``scipy.signal``, ``scipy.optimize``) are imported inside the
functions that use them (fits, long-block filtering, a root search), not at the top of
a module: every node process imports the core modules of its block, and importing
``scipy.signal`` (which imports ``scipy.stats``) costs about 1.5 s of CPU, in each of
a graph's node processes.  test/test_node_imports.py checks that the node processes
of the default graph do not import them.
"""
