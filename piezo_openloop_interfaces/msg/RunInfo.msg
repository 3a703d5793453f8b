# piezo_openloop_interfaces/msg/RunInfo: how a run was made.
# The recorder writes one on <namespace>/run_info (default /piezo/run_info) at the start
# of every bag; offline tools write one too.  Bags written before this package existed
# name the same definition piezo_openloop/msg/RunInfo (still read).
builtin_interfaces/Time start_time  # header stamp of sample k = 0 (t_start of the run)
string package_version              # piezo_openloop.__version__ that made the run
string config_yaml                  # full configuration snapshot (ROS 2 params YAML)
string scenario                     # reference scenario name
string[] stage_names                # compensator stages in chain order
bool[] stage_enabled                # one entry per stage_names entry
string plant_preset                 # simulated plant preset, "" for real hardware
string[] channel_names              # actuator channels, as in JointState.name
float64 sample_rate_hz              # Hz
string notes                        # free text
