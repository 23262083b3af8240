"""The body: the MuJoCo hexapod (``assets/``), model helpers (``model``) and, later, the sim service."""
