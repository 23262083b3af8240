# The bus topics of cns (design brief §3): one entry per topic, read by schemas/topics.py.
#
# Full key expression: <prefix>/<robot>/<key>, robot "phage" unless the launch file says otherwise.
# <key> starts with the service that owns the topic: its publisher for data, the service that
# carries it out for commands (leg_damage, launcher_control). {placeholders} are filled by
# schemas.topics.key(..., service=..., host=...).
#
#   message       message name in package cns.v1 (schemas/*.proto)
#   rate_hz       nominal rate [Hz]; null = on demand
#   period_ticks  sim ticks between messages for tick-driven topics (200 Hz / period_ticks), else null
#   publisher     service that sends it ("*" = every service, key starts with {service})
#   subscribers   services that read it (the recorder and foxglove read cns/<robot>/** and are not listed)
#   latest        true: receivers keep the latest value only (ring channel of size 1);
#                 false: every message is handled (FIFO channel)
#   pattern       pub (put / subscribe) or query (get / queryable, with a reply message)
version: 1
prefix: cns
liveliness: alive/{service}  # liveliness tokens: cns/<robot>/alive/<service>
services: [sim, cpg, mid, high, camera, launcher, cli, recorder, foxglove]

topics:
  - name: proprioception
    key: sim/proprioception
    message: Proprioception
    rate_hz: 200
    period_ticks: 1
    publisher: sim
    subscribers: [cpg, mid, high, camera]
    latest: true
    doc: joint angles, IMU, foot contacts and forces; cpg reads it for a bumpless start; in lockstep once per block of ticks, the earlier ticks as rows (earlier) that inputs drop and the recorder writes

  - name: body_state
    key: sim/body_state
    message: BodyState
    rate_hz: 200
    period_ticks: 1
    publisher: sim
    subscribers: [camera, launcher]
    latest: true
    doc: ground-truth torso pose and velocities (privileged); the launcher scores the run from it (cns up --json); in lockstep once per block, as proprioception

  - name: clock
    key: sim/clock
    message: Clock
    rate_hz: 200
    period_ticks: 1
    publisher: sim
    subscribers: [cpg, mid, high, camera]
    latest: true
    doc: sim tick, sim time and clock mode (realtime | lockstep); in lockstep once per block of ticks, at the tick the sim asks for

  - name: privileged_terrain
    key: sim/privileged_terrain
    message: PrivilegedTerrain
    rate_hz: 1.67
    period_ticks: 120
    publisher: sim
    subscribers: [high]
    latest: true
    doc: height samples in the yaw frame, headings to the two targets and the final target reached (teacher), on high-level ticks

  - name: joint_targets
    key: cpg/joint_targets
    message: JointTargets
    rate_hz: 200
    period_ticks: 1
    publisher: cpg
    subscribers: [sim]
    latest: true
    doc: 18 joint position targets (in lockstep a block of ticks x 18, one per mid period); the sim holds the last ones when the cpg is lost

  - name: cpg_state
    key: cpg/state
    message: CpgState
    rate_hz: 200
    period_ticks: 1
    publisher: cpg
    subscribers: [mid, high]
    latest: true
    doc: morphology m_p and ω_m (end of the policy input s), actions in effect, oscillator state

  - name: cpg_command
    key: mid/cpg_command
    message: CpgCommand
    rate_hz: 16.67
    period_ticks: 12
    publisher: mid
    subscribers: [cpg]
    latest: true
    doc: ventromedial action [μ, ω] ∈ [-1, 1]^12

  - name: skill
    key: high/skill
    message: Skill
    rate_hz: 1.67
    period_ticks: 120
    publisher: high
    subscribers: [mid]
    latest: true
    doc: skill z in the unit disk; mid keeps the last one when high is lost

  - name: lateral_command
    key: high/lateral_command
    message: LateralCommand
    rate_hz: 1.67
    period_ticks: 120
    publisher: high
    subscribers: [cpg]
    latest: true
    doc: lateral pathway δm_p (applied once per message, eq. (5)), ‖z‖ / ω_m and the rest at the goal

  - name: depth
    key: camera/depth
    message: DepthImage
    rate_hz: 10
    period_ticks: 20
    publisher: camera
    subscribers: [high]
    latest: true
    doc: depth image, 32FC1 in metres, laid out like foxglove.RawImage (student)

  - name: heartbeat
    key: "{service}/heartbeat"
    message: Heartbeat
    rate_hz: 10
    period_ticks: null
    publisher: "*"
    subscribers: [launcher, sim, cpg, mid, high, cli]
    latest: false
    doc: state, pid and per-input counters, on a wall timer (detects hangs); FIFO, one subscriber sees all services

  - name: leg_damage
    key: sim/leg_damage
    message: LegDamage
    rate_hz: null
    period_ticks: null
    publisher: cli
    subscribers: [sim]
    latest: false
    doc: break or repair one leg (joints held at fixed angles)

  - name: launcher_control
    key: "launcher/{host}/control"
    message: LauncherRequest
    reply: LauncherReply
    pattern: query
    rate_hz: null
    period_ticks: null
    publisher: cli
    subscribers: [launcher]
    latest: false
    doc: "ps | kill | restart | down; query cns/<robot>/launcher/*/control to reach every host"
