"""What the trainers of every level share: small networks (``networks``) and the policy checkpoint
format (``checkpoint``, docs/checkpoints.md). The trainers themselves live with their level
(``services/mid``, ``services/high``) and import from here, never copy (STYLE.md item 7)."""
