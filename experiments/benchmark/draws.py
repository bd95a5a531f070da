"""The benchmark's three sets of draws, disjoint by construction.

- **training**: the draws a tuning study's trials are scored on (a tune spec's ``seed``);
- **validation**: the draws that choose among a study's candidates and decide when it has
  converged (its ``validation_seed``);
- **test**: the draws the leaderboard is made of (``auvtrack benchmark``'s seed, a tune
  spec's ``test_seed``), which no tuning ever flies.

A set is named by its seed. Draw ``d`` of scenario ``s`` in the set of seed ``S`` is the campaign
draw ``d`` (:func:`~auvtrack.experiments.campaign.draw_factors`) under the scenario's own seed
:func:`scenario_seed`, ``S * 2**20 + crc32(s) mod 2**20``: an injective map of ``(S, s)`` (for
``S < 2**43`` and scenario tags that differ), so every draw of one set is keyed apart from every
draw of another, and each scenario of a set draws its own (ODIN's line and helix do not fly
the same model errors). Two sets of one seed are refused by name (:func:`check_disjoint`).
"""

import zlib

__all__ = ["SETS", "scenario_seed", "scenario_tag", "check_disjoint", "MAX_SET_SEED"]

#: The three sets, in the order a result is made of them.
SETS = ("training", "validation", "test")
_TAG_BITS = 20
#: The largest seed of a set: its scenarios' seeds stay within a campaign's 0 .. 2**63 - 1.
MAX_SET_SEED = 2**43 - 1


def scenario_tag(scenario):
    """The scenario's tag in its seeds: ``crc32(name) mod 2**20``.

    Parameters
    ----------
    scenario : str
    """
    return zlib.crc32(scenario.encode()) % (1 << _TAG_BITS)


def scenario_seed(seed, scenario):
    """The campaign seed of ``scenario``'s draws in the set of seed ``seed``.

    Parameters
    ----------
    seed : int
        The set's seed, 0 .. :data:`MAX_SET_SEED`.
    scenario : str

    Returns
    -------
    int
        ``seed * 2**20 + scenario_tag(scenario)``.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SET_SEED:
        raise ValueError(f"a set's seed: a whole number 0 .. {MAX_SET_SEED} (got {seed!r})")
    return (seed << _TAG_BITS) + scenario_tag(scenario)


def check_disjoint(seeds, where, scenarios=()):
    """Refuse sets of draws that would share draws: two sets of one seed, or two scenarios of one tag.

    Parameters
    ----------
    seeds : dict
        ``{set name: seed}``, e.g. ``{"training": 1, "validation": 2, "test": 20261219}``.
    where : str
        What holds them, for the message (``"tune spec odin-line-helix"``).
    scenarios : sequence of str, optional
        The scenarios the sets draw for.

    Raises
    ------
    ValueError
        Naming both sets (or both scenarios) and what to do.
    """
    seen = {}
    for name, seed in seeds.items():
        scenario_seed(seed, "")                      # the seed's own range
        if seed in seen:
            raise ValueError(f"{where}: the {name} seed {seed} is the {seen[seed]} seed: the {name} draws would "
                             f"be the {seen[seed]} draws; give each set of draws its own seed")
        seen[seed] = name
    tags = {}
    for s in scenarios:
        t = scenario_tag(s)
        if t in tags and tags[t] != s:
            raise ValueError(f"{where}: scenarios {tags[t]!r} and {s!r} have one tag ({t}) in their seeds and would "
                             "fly the same draws; rename one")
        tags[t] = s
