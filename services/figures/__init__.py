"""Figures drawn from arrays (matplotlib, no level imported), so any level or command can draw them:
``gait``: the stance/swing diagram of Fig. 2b / 3c."""
