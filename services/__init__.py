"""cns: a CNS-inspired hierarchical controller for an 18-DOF hexapod.

Each sub-package is one level of the nervous system (``cpg``, ``mid``, ``high``), the body
(``sim``), the eyes (``camera``), or the shared machinery that runs them (``runtime``, ``tools``).
"""

__version__ = "0.1.0"
