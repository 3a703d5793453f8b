"""One run of the node graph: the chain's blocks built from validated parameters
(:mod:`.chain`), a run's resolved configuration (:mod:`.runconfig`), the same chain
offline (:mod:`.simulate`, :mod:`.closed_loop`), and the launcher that starts the node
processes over DDS on loopback (:mod:`.launcher`, :mod:`.procs`, :mod:`.rosenv`).
No rclpy import: nodes are child processes."""
