"""The soak (issue 18, docs/soak.md): the whole stack hurt at random for minutes, then checked.

``soak`` runs it (``cns soak``), ``check`` is the recording check: every message a publisher sent while a recorder
was up is in that recorder's file. Above the launcher and the recorder, which it drives and reads.
"""
