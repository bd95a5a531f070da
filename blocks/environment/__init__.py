"""Environment: the disturbance wrench (:mod:`.disturbances`) and the ocean current
(:mod:`.ocean_current`) as blocks.

The public names are gathered in :mod:`auvtrack.blocks`.
"""
