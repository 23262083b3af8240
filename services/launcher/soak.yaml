# The stack `cns soak` starts and then hurts (docs/soak.md). Not for `cns up` alone: CNS_SOAK_DIR (the soak's
# folder, where every recorder life writes its own file) is set by `cns soak`.
#
# As the default stack (default.yaml), with three differences: plain flat ground (no course, so the robot walks
# on as long as the soak lasts instead of standing at a last target), the commander as the high level (z along
# the torso: it walks on where the student would look for targets on plain ground) and a recorder that writes
# every message to the OS as it arrives (--unchunked: a SIGKILL loses only what is in flight) into a new file per
# life and is started again whatever ended it. Every service restarts without a limit: the soak kills them
# again and again.
robot: ${CNS_ROBOT:-phage}
hub: ${CNS_ZENOH_HUB:-tcp/127.0.0.1:7447}
control: ${CNS_LAUNCHER_CONTROL:-tcp/127.0.0.1:7446}
record: true

services:
  recorder:
    module: services.recorder
    args: ["--unchunked", "${CNS_SOAK_DIR}"]
    enabled_if: {record: true}
    # ahead of the others on the CPU: a recorder starved for tens of ms (restarts of torch-loading levels on a
    # 2-core machine) lets the sim's link toward it overflow and drop (docs/soak.md)
    nice: -5
    restart: always
    backoff_s: 0.2
    max_restarts: null
    stop_timeout_s: 10  # time to finish the MCAP file

  sim:
    module: services.sim
    args: ["--start-gate"]
    restart: on-failure
    backoff_s: 1
    max_restarts: 5
    healthy_timeout_s: 60

  cpg:
    module: services.cpg
    depends_on: {sim: started}
    restart: on-failure
    backoff_s: 0.2
    max_restarts: null

  mid:
    module: services.mid
    args: ["--checkpoint", "{root}/checkpoints/mid/policy.pt"]
    depends_on: {cpg: started}
    restart: on-failure
    backoff_s: 0.2
    max_restarts: null
    healthy_timeout_s: 60

  high:
    module: services.high
    args: ["--commander"]
    depends_on: {mid: started}
    restart: on-failure
    backoff_s: 0.2
    max_restarts: null
    healthy_timeout_s: 60

  camera:
    module: services.camera
    depends_on: {sim: started, high: started}
    restart: on-failure
    backoff_s: 0.2
    max_restarts: null
    env: {MUJOCO_GL: "${MUJOCO_GL:-egl}"}
