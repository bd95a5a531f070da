"""Guidance: the desired trajectory ``eta_d`` and its first two derivatives, as blocks
(:mod:`.reference`: the paper's line and helix, and a spline through waypoints).

The public names are gathered in :mod:`auvtrack.blocks`.
"""
