"""The mid level (cerebellum / M1): the skill policy π(a|s, z) of Methods §3.3 as a service.

``policy_io`` builds its input [s, z] from bus messages and turns its action into a CpgCommand;
``node`` is the process (``python -m services.mid --checkpoint PATH``)."""
