# The stack `cns up` starts when no launch file is given (format: docs/launcher.md).
#
# Always: the body (sim, the Zenoh hub) and the spinal cord (cpg). The learned levels only where
# their checkpoints exist under `root` (default: the repository root): mid needs
# checkpoints/mid/policy.pt, high needs mid and its policy CNS_HIGH_POLICY: the depth-image student
# checkpoints/student/policy.pt (`cns up`, on the task course or the flat course), or the task's
# teacher checkpoints/high/T/policy.pt (`cns up --task T --teacher`); the camera runs only together
# with high. The recorder writes runs/<run>.mcap (off with `cns up --no-record`); it is optional,
# so a checkout without services.recorder still starts. Headless: no viewer; the camera
# renders offscreen with MUJOCO_GL (egl unless set).
#
# Start together: every process is spawned at once (the `started` edges order the spawns, the stop
# order and the skipping, never the health), and the sim holds tick 0 (--start-gate) until every
# service of this host is healthy: the launcher opens the start gate then (docs/launcher.md).
robot: ${CNS_ROBOT:-phage}
hub: ${CNS_ZENOH_HUB:-tcp/127.0.0.1:7447}
control: ${CNS_LAUNCHER_CONTROL:-tcp/127.0.0.1:7446}
record: true
recording: runs/{run}.mcap

services:
  recorder:  # first, so it sees the other services' first messages; stopped last
    module: services.recorder
    args: ["{recording}"]
    optional: true
    enabled_if: {record: true}
    restart: "no"
    stop_timeout_s: 10  # time to finish the MCAP file

  sim:
    module: services.sim
    args: ["--start-gate"]
    restart: on-failure
    backoff_s: 1
    max_restarts: 5
    healthy_timeout_s: 60  # MuJoCo model compile on a slow machine

  cpg:
    module: services.cpg
    depends_on: {sim: started}
    restart: on-failure
    backoff_s: 0.5
    max_restarts: 10

  mid:
    module: services.mid
    args: ["--checkpoint", "{root}/checkpoints/mid/policy.pt"]
    depends_on: {cpg: started}
    enabled_if: {checkpoint_exists: checkpoints/mid/policy.pt}
    restart: on-failure
    backoff_s: 0.5
    max_restarts: 10
    healthy_timeout_s: 60  # loads torch and the policy

  high:  # CNS_HIGH_POLICY: the student, or with `cns up --task T --teacher` the task's teacher
    module: services.high
    args: ["--policy", "{root}/${CNS_HIGH_POLICY:-checkpoints/student/policy.pt}"]
    depends_on: {mid: started}
    enabled_if: {checkpoint_exists: "${CNS_HIGH_POLICY:-checkpoints/student/policy.pt}"}
    restart: on-failure
    backoff_s: 0.5
    max_restarts: 10
    healthy_timeout_s: 60

  camera:
    module: services.camera
    args: ["--noise", "student"]  # the noise the student was trained with (docs/student.md)
    depends_on: {sim: started, high: started}  # skipped whenever high is
    restart: on-failure
    backoff_s: 0.5
    max_restarts: 10
    env: {MUJOCO_GL: "${MUJOCO_GL:-egl}"}

  foxglove:  # cns up --foxglove [PORT]: the bus live in Foxglove (docs/foxglove.md)
    module: services.viz
    args: ["--port", "${CNS_FOXGLOVE_PORT:-8765}"]
    optional: true
    enabled_if: {env_set: CNS_FOXGLOVE_PORT}
    restart: on-failure
    backoff_s: 1
    max_restarts: 5
