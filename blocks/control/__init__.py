"""Control: the gains (:mod:`.gains`), the ANITSMC and APISM controllers (:mod:`.sliding_mode`),
the first-order ANITSMC of the paper's Section 3 (:mod:`.first_order`), and thruster allocation
(:mod:`.allocation`). Imports nothing of :mod:`auvtrack.blocks.navigation`.

The public names are gathered in :mod:`auvtrack.blocks`.
"""
