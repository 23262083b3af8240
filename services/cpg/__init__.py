"""Spinal cord: the CPG module of Methods §3.1–3.2.

- ``oscillator``: the Hopf rhythm generator of eq. (1)–(3) and its variants (NoAlpha, CPG-RL, frozen α);
- ``morphology``: the morphological parameters m_p, Table 1 and the update of eq. (5);
- ``pose``: the desired pose solver of eq. (4);
- ``ik``: analytic 3-DOF leg inverse and forward kinematics;
- ``cpg``: all of the above vectorised over N robots, the object the runtimes and the service use.
"""
