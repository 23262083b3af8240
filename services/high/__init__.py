"""The high level (cortex / basal ganglia), Methods §3.4: the teacher policy η(a^h | s, s^e) on the
bus (``node``), or a commander that sends z and δm_p from the command line or the keyboard
(``commander``). ``python -m services.high --checkpoint PATH`` or ``--commander``."""
