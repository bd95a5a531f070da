"""Guidance: the desired trajectory ``eta_d`` and its first two derivatives, as blocks
(:mod:`.reference`: the paper's line and helix, a spline through timed poses;
:mod:`.waypoint_guidance`: waypoints flown within speed and acceleration limits).

The public names are gathered in :mod:`auvtrack.blocks`.
"""
