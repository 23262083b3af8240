# Two machines (docs/bus.md#two-machines): the body runs the sim and the camera, the brain runs the
# cpg, mid and high levels. Same file on both, one launcher per machine:
#
#   body$  CNS_BODY_ADDR=192.168.1.10 CNS_BRAIN_ADDR=192.168.1.20 cns up two_hosts.yaml --host body
#   brain$ CNS_BODY_ADDR=192.168.1.10 CNS_BRAIN_ADDR=192.168.1.20 cns up two_hosts.yaml --host brain
#
# The sim on the body is the Zenoh hub; every process listens on its own machine's address (port 0)
# and connects to the hub and to the body's launcher, nothing else (multicast scouting stays off).
# The defaults are the addresses of tests/test_multihost.py's network namespaces.
robot: ${CNS_ROBOT:-phage}
hub: tcp/${CNS_BODY_ADDR:-10.77.0.1}:7447
record: false
hosts:
  body:
    listen: ["tcp/${CNS_BODY_ADDR:-10.77.0.1}:0"]
    control: tcp/${CNS_BODY_ADDR:-10.77.0.1}:7446
  brain:
    listen: ["tcp/${CNS_BRAIN_ADDR:-10.77.0.2}:0"]
    control: tcp/${CNS_BRAIN_ADDR:-10.77.0.2}:7446
    connect: ["tcp/${CNS_BODY_ADDR:-10.77.0.1}:7446"]

services:
  sim:
    module: services.sim
    host: body
    restart: on-failure
    healthy_timeout_s: 60
  cpg:
    module: services.cpg
    host: brain
    depends_on: {sim: healthy}
    restart: on-failure
    backoff_s: 0.5
  mid:
    module: services.mid
    args: ["--checkpoint", "{root}/checkpoints/mid/policy.pt"]
    host: brain
    depends_on: {cpg: healthy}
    enabled_if: {checkpoint_exists: checkpoints/mid/policy.pt}
    restart: on-failure
    healthy_timeout_s: 60
  high:
    module: services.high
    args: ["--checkpoint", "{root}/checkpoints/high/${CNS_TASK:-no-task}/policy.pt"]
    host: brain
    depends_on: {mid: healthy}
    enabled_if: {env_set: CNS_TASK, checkpoint_exists: "checkpoints/high/${CNS_TASK:-no-task}/policy.pt"}
    restart: on-failure
    healthy_timeout_s: 60
  camera:
    module: services.camera
    host: body
    depends_on: {sim: healthy, high: started}
    restart: on-failure
    env: {MUJOCO_GL: "${MUJOCO_GL:-egl}"}
