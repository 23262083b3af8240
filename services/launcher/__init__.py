"""The launcher (design brief §5): ``cns up`` starts a launch file's services in dependency order,
restarts them by their policy and answers ``cns ps | kill | restart | down`` over Zenoh.

- ``config``: the launch-file format (YAML) as checked frozen dataclasses; ``default.yaml`` is the
  stack ``cns up`` starts without a file;
- ``supervisor``: one host's launcher (processes, logs, restart policy, the control queryable);
- ``client``: requests to running launchers from any machine;
- ``cli``: the ``up``, ``ps``, ``kill``, ``restart`` and ``down`` sub-commands;
- ``example_service``: the smallest service the launcher can run.

Docs: docs/launcher.md.
"""
