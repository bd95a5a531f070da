"""The vehicle side of a link: the simulated vehicle endpoint and ``auvtrack serve``. Imports
:mod:`auvtrack.core`, ``plant``, ``links`` and ``sim``.
"""
