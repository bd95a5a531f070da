"""A tuning campaign's spec (TOML): the scenarios, the three sets of draws, the cost and the budget.

::

    name = "line"
    scenarios = ["line"]
    draws = 8               # training draws per scenario and trial
    seed = 1                # the training draws' seed
    validation_seed = 2     # the validation draws' seed (they choose the result, and stop the study)
    validation_draws = 8    # per scenario
    test_seed = 20261219    # the test draws' seed (auvtrack benchmark's): never flown here, only kept apart
    duration = 40.0         # s, optional: the scenario's
    allocation = "naive"
    sampler_seed = 0        # the TPE sampler's seed
    trials_per_dimension = 25    # the budget: this many trials per parameter of the gain space
    patience = 25                # the stopping rule: stop when the last `patience` trials ...
    min_improvement = 0.01       # ... lowered the best validation cost by less than this fraction
    max_budget_factor = 2.0      # a budget that ends unconverged grows, up to this many times itself

    [cost]
    after_s = 10.0
    thrust_variation_weight = 0.01
    saturation_share = 0.5
    penalty = 1e4

    [factors]
    "model.mass" = {dist = "uniform", low = 0.8, high = 1.2}

The three seeds name three sets of draws, disjoint by construction (:mod:`.draws`): a spec whose
seeds collide is refused naming both, and each scenario of a set draws its own.
"""

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..campaign import parse_spec as parse_campaign_spec
from ..campaign.spec import _toml_value
from ..runs import ALLOCATIONS
from .draws import check_disjoint, scenario_seed
from .flights import Cost

__all__ = ["TuneSpec", "parse_tune_spec", "load_tune_spec", "example_tune_spec", "TUNE_SPECS", "EXAMPLE_FACTORS",
           "TEST_SEED"]

#: The test draws' seed: ``auvtrack benchmark``'s, which no tuning spec flies.
TEST_SEED = 20261219
#: Fields renamed when the held-out draws became the validation set.
_RENAMED = {"holdout_seed": "validation_seed", "holdout_draws": "validation_draws"}


@dataclass(frozen=True)
class TuneSpec:
    """A tuning campaign (the module docstring's TOML).

    Attributes
    ----------
    name : str
    scenarios : tuple of str
    draws, validation_draws : int
        Per scenario.
    seed, validation_seed, test_seed, sampler_seed : int
        The training, validation and test sets' seeds (distinct), and the sampler's.
    duration, dt : float or None
        (s); None: the scenario's.
    allocation : str
    success_band, success_by : float
        (m), (s): a run succeeds when it settles within the band by then.
    factors : dict
        The campaign's ``[factors]`` table.
    cost : Cost
    trials_per_dimension : int
        The budget per parameter of the gain space.
    patience : int
        The stopping rule's window (trials).
    min_improvement : float
        The stopping rule's fraction: a study has converged when its last ``patience`` trials
        lowered the best validation cost by less than this share of it.
    max_budget_factor : float
        A study that ends its budget unconverged grows it by ``patience`` trials at a time, up to
        this many times the first budget.
    """

    name: str = "tune"
    scenarios: tuple = ("line",)
    draws: int = 8
    seed: int = 1
    validation_seed: int = 2
    validation_draws: int = 8
    test_seed: int = TEST_SEED
    sampler_seed: int = 0
    duration: float = None
    dt: float = None
    allocation: str = "naive"
    success_band: float = 0.05
    success_by: float = 20.0
    factors: dict = field(default_factory=dict)
    cost: Cost = field(default_factory=Cost)
    trials_per_dimension: int = 25
    patience: int = 25
    min_improvement: float = 0.01
    max_budget_factor: float = 2.0

    def campaign(self, controllers, seed, draws, scenario):
        """The :class:`~auvtrack.experiments.campaign.CampaignSpec` of one scenario's draws in the
        set of seed ``seed`` (the scenario's own seed of it, ``draws.scenario_seed``).
        """
        data = {"name": self.name, "runs": draws * len(controllers), "seed": scenario_seed(seed, scenario),
                "scenarios": [scenario], "controllers": list(controllers), "allocation": self.allocation,
                "factors": self.factors, "success_band": self.success_band, "success_by": self.success_by}
        for key in ("duration", "dt"):
            if getattr(self, key) is not None:
                data[key] = getattr(self, key)
        return parse_campaign_spec(data)

    def seeds(self):
        """``{set: seed}`` of the three sets of draws."""
        return {"training": self.seed, "validation": self.validation_seed, "test": self.test_seed}

    def draws_text(self, which):
        """``"seed 2, 6 draws of each of line, helix"``: a set of the spec's draws, for a record.

        Parameters
        ----------
        which : str
            ``"training"`` or ``"validation"``.
        """
        n = self.draws if which == "training" else self.validation_draws
        return f"seed {self.seeds()[which]}, {n} draws of each of {', '.join(self.scenarios)}"


def _integer(kw, key, low):
    v = kw.get(key, low)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ValueError(f"tune spec: field '{key}': an integer >= {low} (got {v!r})")


def parse_tune_spec(data):
    """A :class:`TuneSpec` from TOML text or its parsed dict.

    Parameters
    ----------
    data : str or dict
        TOML text (the module docstring's), or the dict it parses to.

    Raises
    ------
    ValueError
        Naming the field, for a malformed spec or seeds that collide.
    """
    if isinstance(data, str):
        try:
            data = tomllib.loads(data)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"tune spec: not valid TOML: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError("tune spec: a table of settings")
    renamed = sorted(set(data) & set(_RENAMED))
    if renamed:
        raise ValueError(f"tune spec: field(s) {renamed} are now {[_RENAMED[k] for k in renamed]}: the held-out "
                         "draws are the validation set (they choose the result); the test set is the benchmark's")
    known = {f.name for f in dataclasses.fields(TuneSpec)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"tune spec: unknown field(s) {unknown}; valid are {sorted(known)}")
    kw = dict(data)
    if isinstance(kw.get("scenarios"), str):
        kw["scenarios"] = (kw["scenarios"],)
    if isinstance(kw.get("scenarios"), list):
        kw["scenarios"] = tuple(kw["scenarios"])
    for key in ("draws", "validation_draws", "trials_per_dimension", "patience"):
        _integer(kw, key, 1)
    for key in ("seed", "validation_seed", "test_seed", "sampler_seed"):
        _integer(kw, key, 0)
    v = kw.get("min_improvement", 0.01)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v < 1:
        raise ValueError(f"tune spec: field 'min_improvement': a fraction in [0, 1) (got {v!r})")
    v = kw.get("max_budget_factor", 2.0)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 1:
        raise ValueError(f"tune spec: field 'max_budget_factor': a number >= 1 (got {v!r})")
    if kw.get("allocation", "naive") not in ALLOCATIONS:
        raise ValueError(f"tune spec: field 'allocation': one of {list(ALLOCATIONS)} (got {kw['allocation']!r})")
    cost = kw.get("cost", {})
    if not isinstance(cost, dict):
        raise ValueError("tune spec: field 'cost': a table of after_s, thrust_variation_weight, saturation_share, "
                         "penalty")
    cost_keys = {f.name for f in dataclasses.fields(Cost)}
    bad = sorted(set(cost) - cost_keys)
    if bad:
        raise ValueError(f"tune spec: field 'cost': unknown {bad}; valid are {sorted(cost_keys)}")
    try:
        kw["cost"] = Cost(**cost)
    except ValueError as exc:
        raise ValueError(f"tune spec: field {exc}") from None
    if not isinstance(kw.get("factors", {}), dict):
        raise ValueError("tune spec: field 'factors': a table of name = {dist = ..., ...}")
    spec = TuneSpec(**kw)
    if isinstance(spec.duration, (int, float)) and not spec.duration > spec.cost.after_s:
        raise ValueError(f"tune spec: field 'duration': {spec.duration:g} s, but the cost counts from "
                         f"cost.after_s = {spec.cost.after_s:g} s on; give a longer duration")
    check_disjoint(spec.seeds(), f"tune spec {spec.name} (fields seed, validation_seed, test_seed)", spec.scenarios)
    try:                                   # the campaign's own checks: scenarios, factors, duration, ...
        for scenario in spec.scenarios:
            spec.campaign(("anitsmc",), spec.seed, 1, scenario)
        if not spec.scenarios:
            raise ValueError("field 'scenarios': a non-empty list")
    except ValueError as exc:
        raise ValueError(f"tune spec: {str(exc).removeprefix('campaign spec: ')}") from None
    return spec


def load_tune_spec(path):
    """A :class:`TuneSpec` from a TOML file (``ValueError`` naming the file and the field).

    Parameters
    ----------
    path : str or Path
        The TOML file.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"tune spec {path}: cannot read it ({exc.strerror})") from None
    try:
        return parse_tune_spec(text)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def example_tune_spec(vehicle="odin"):
    """The training campaign that chose ``vehicle``'s default gains (``auvtrack tune-defaults``).

    ODIN: the paper's line and helix, 6 draws each; the BlueROV2 Heavy: its helix with the
    T200 model, 12 draws. In both, each term of the controller's model is off by up to 20%, the
    scenario's disturbance 0.5 to 1.5 times, the start spread by 0.1 m and 5 deg of yaw; 40 s
    runs; as many validation draws, of another seed, and the benchmark's test seed kept apart.

    Parameters
    ----------
    vehicle : str
        A key of ``TUNE_SPECS``.
    """
    if vehicle not in TUNE_SPECS:
        raise ValueError(f"no tuning spec for vehicle {vehicle!r}; there are {sorted(TUNE_SPECS)}")
    return parse_tune_spec(TUNE_SPECS[vehicle])


#: The factors of :func:`example_tune_spec` and of the benchmark's draws.
EXAMPLE_FACTORS = """\
"model.mass" = { dist = "uniform", low = 0.8, high = 1.2 }
"model.inertia" = { dist = "uniform", low = 0.8, high = 1.2 }
"model.added_mass" = { dist = "uniform", low = 0.8, high = 1.2 }
"model.linear_damping" = { dist = "uniform", low = 0.8, high = 1.2 }
"model.quadratic_damping" = { dist = "uniform", low = 0.8, high = 1.2 }
"disturbance.amplitude" = { dist = "uniform", low = 0.5, high = 1.5 }
"initial.x" = { dist = "normal", mean = 0.0, std = 0.1 }
"initial.y" = { dist = "normal", mean = 0.0, std = 0.1 }
"initial.z" = { dist = "normal", mean = 0.0, std = 0.1 }
"initial.yaw" = { dist = "truncnormal", mean = 0.0, std = 5.0, low = -15.0, high = 15.0 }
"""


def _tune_spec_text(name, scenarios, draws):
    """A vehicle's tuning spec as TOML: its scenarios and draws, the shared seeds, cost and factors."""
    return f"""\
# auvtrack tune THIS.toml --controller NAME --out DIR
name = "{name}"
scenarios = {_toml_value(list(scenarios))}
draws = {draws}
seed = 1
validation_seed = 2
validation_draws = {draws}
test_seed = {TEST_SEED}
sampler_seed = 0
duration = 40.0
allocation = "naive"
trials_per_dimension = 25
patience = 25
min_improvement = 0.01
max_budget_factor = 2.0

[cost]
after_s = 10.0
thrust_variation_weight = 0.01
saturation_share = 0.5
penalty = 10000.0

[factors]
{EXAMPLE_FACTORS}"""


EXAMPLE_TUNE_SPEC = _tune_spec_text("odin-line-helix", ("line", "helix"), 6)
BLUEROV2_TUNE_SPEC = _tune_spec_text("bluerov2-helix", ("helix_bluerov2",), 12)

#: The training campaign of each vehicle's default gains, by vehicle (TOML text).
TUNE_SPECS = {"odin": EXAMPLE_TUNE_SPEC, "bluerov2_heavy": BLUEROV2_TUNE_SPEC}
