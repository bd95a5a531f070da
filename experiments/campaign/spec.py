"""A campaign's specification: what to run, how often, and what varies. TOML and the same as a
Python object (:class:`CampaignSpec`), each turned into the other without loss.

Run ``i`` simulates case ``i % len(cases)`` (a scenario and a controller, scenario-major) with
draw ``i // len(cases)`` of the factors: the controllers of one draw meet the same model error,
water and start, so a comparison between them is paired.
"""

import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass, field

from ...blocks import Gains, controller_names, get_controller
from ...blocks.control.registry import LEARNED
from ...plant import load_vehicle
from ..best_gains import read_best
from ..runs import ALLOCATIONS, ESTIMATOR_KINDS, FEEDBACKS
from ..scenarios import EXTENSIONS, SCENARIOS, get_scenario
from .factors import Factor

__all__ = ["CampaignSpec", "load_spec", "parse_spec", "example_spec", "METRIC_COLUMNS", "MAX_RUNS", "MAX_BATCHES",
           "MAX_STEPS", "MIN_STEPS", "INT64_MAX"]

#: How runs are simulated (:class:`CampaignSpec`'s ``method``).
METHODS = ("auto", "compiled", "fused")
#: The metrics a spec may rank the worst runs by (columns of the results).
METRIC_COLUMNS = ("settle_5cm_s", "settle_2cm_s", "pos_rms_ss_m", "pos_max_ss_m", "att_rms_ss_rad", "vel_rms_ss",
                  "sat_fraction_after_10s", "thrust_tv_per_s", "thrust_tv_per_s_after_10s")
_GAIN_FIELDS = tuple(f.name for f in dataclasses.fields(Gains))
#: The most runs a campaign may have.
MAX_RUNS = 10_000_000
#: The most batches (result files) a campaign may have: ``ceil(runs / batch)``.
MAX_BATCHES = 100_000
#: The most and fewest controller steps a run may have: ``duration / dt``. A run holds its
#: states and outputs for every step (up to about 4 kB a step, with an estimator's covariance
#: in the state), so a run at the limit holds up to about 4 GB in its worker.
MAX_STEPS = 1_000_000
MIN_STEPS = 10
#: The largest integer a results column holds (Parquet's int64).
INT64_MAX = 2**63 - 1


@dataclass(frozen=True)
class CampaignSpec:
    """A Monte Carlo campaign.

    Attributes
    ----------
    runs : int
        Number of runs (simulations) in all, 1 .. ``MAX_RUNS`` (ten million).
    seed : int
        Master seed, 0 .. ``INT64_MAX`` (2**63 - 1): run ``i`` is a pure function of
        ``(seed, i)``.
    name : str
    scenarios : tuple of str
        Scenario names (:data:`~auvtrack.experiments.SCENARIOS` or extensions).
    controllers : tuple of str
        Names of the registry (:func:`~auvtrack.get_controller`): shipped, a learned policy's
        (``auvtrack.blocks.control.registry.LEARNED``), an entry point's, or ``package.module:factory``.
    gains : dict
        ``{controller: {Gains field: value}}`` replacing the scenario's gains field by field
        (a controller whose gains are a :class:`~auvtrack.Gains`: ANITSMC, APISM).
    tuned : dict
        ``{controller: point}``: the controller flies at this point of its gain space
        (its descriptor's ``gain_space``), for each scenario's model. In TOML a
        point is a table (``pid = {bandwidth = 1.5}``) or the path of a ``best.toml`` of
        ``auvtrack tune`` for that controller (relative to the working folder), read when the
        spec is parsed: the spec then holds the point.
    duration, dt : float or None
        Run length and controller sample time (s); None: the scenario's. Each scenario's run
        has ``duration / dt`` steps, ``MIN_STEPS`` (10) .. ``MAX_STEPS`` (a million).
    feedback : {"truth", "raw", "kf"}
    estimator : {"ukf", "ekf", "kf", "ins"}
        With ``feedback = "kf"``.
    allocation : {"naive", "fault_aware"}
    method : {"auto", "compiled", "fused"}
        How each run is simulated: "compiled" flies every run of a case through one compiled
        loop (compiled once, then cached on disk), "fused" through the Python loop of the same
        kernels (no compilation: for short runs, or a block without a kernel); "auto" compiles
        where every block has a kernel. Both give the same numbers. "compiled" with a
        feedback whose estimator has no kernel is refused when the campaign starts, before any
        run flies.
    factors : tuple of Factor
        Integer quantities (``fault.thruster``, ``sensors.seed``) take ``fixed``, ``choice``,
        ``uniform`` or ``truncnormal`` (bounded: never ``normal``), with values in
        0 .. ``INT64_MAX``; ``fault.thruster`` in 1..n, the thrusters of every scenario's
        vehicle; ``fault.at`` bounded in the same way, within 0 .. the run's duration (s).
    batch : int
        Runs per task (and per results file), such that there are at most
        ``MAX_BATCHES`` (100,000) batches.
    keep_worst : int
        Time series kept for the ``keep_worst`` worst runs by ``keep_by`` (per controller),
        0 .. 1000.
    keep_by : str
        A metric of ``METRIC_COLUMNS``.
    keep_runs : tuple of int
        Runs whose time series are kept besides.
    success_band : float
        A run succeeds when its position error stays below this (m) ...
    success_by : float
        ... from this time on (s) (the issue's "settled in 5 cm by t = 20 s and stayed").
    """

    runs: int
    seed: int = 0
    name: str = "campaign"
    scenarios: tuple = ("line",)
    controllers: tuple = ("anitsmc", "apism")
    gains: dict = field(default_factory=dict)
    tuned: dict = field(default_factory=dict)
    duration: float = None
    dt: float = None
    feedback: str = "truth"
    estimator: str = "ukf"
    allocation: str = "naive"
    method: str = "auto"
    factors: tuple = ()
    batch: int = 50
    keep_worst: int = 3
    keep_by: str = "pos_rms_ss_m"
    keep_runs: tuple = ()
    success_band: float = 0.05
    success_by: float = 20.0

    def __post_init__(self):
        if isinstance(self.gains, dict):        # arrays as tuples, so that equal specs compare equal
            object.__setattr__(self, "gains", {c: {k: (tuple(v) if isinstance(v, list) else v) for k, v in g.items()}
                                               if isinstance(g, dict) else g for c, g in self.gains.items()})
        _validate(self)

    @property
    def cases(self):
        """List of (scenario, controller): run ``i`` is case ``i % len(cases)``."""
        return [(s, c) for s in self.scenarios for c in self.controllers]

    def case_of(self, run):
        """``(scenario, controller, draw)`` of run ``run``."""
        cases = self.cases
        scenario, controller = cases[run % len(cases)]
        return scenario, controller, run // len(cases)

    def as_dict(self):
        """The spec as plain data (what :func:`parse_spec` reads)."""
        d = {"name": self.name, "runs": self.runs, "seed": self.seed, "scenarios": list(self.scenarios),
             "controllers": list(self.controllers)}
        for key in ("duration", "dt"):
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        d.update(feedback=self.feedback, estimator=self.estimator, allocation=self.allocation, method=self.method,
                 batch=self.batch,
                 keep_worst=self.keep_worst, keep_by=self.keep_by, keep_runs=list(self.keep_runs),
                 success_band=self.success_band, success_by=self.success_by)
        if self.gains:
            d["gains"] = {c: {k: (list(v) if isinstance(v, tuple) else v) for k, v in g.items()}
                          for c, g in self.gains.items()}
        if self.tuned:
            d["tuned"] = {c: dict(point) for c, point in self.tuned.items()}
        d["factors"] = {f.name: f.as_dict() for f in self.factors}
        return d

    def to_toml(self):
        """The spec as TOML text (:func:`parse_spec` of it gives this spec back)."""
        return _toml(self.as_dict())


def parse_spec(data):
    """A :class:`CampaignSpec` from TOML text or its parsed dict.

    Parameters
    ----------
    data : str or dict
        TOML text, or the dict it parses to.

    Raises
    ------
    ValueError
        Naming the field, when the spec is malformed (nothing has run yet).
    """
    if isinstance(data, str):
        try:
            data = tomllib.loads(data)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"campaign spec: not valid TOML: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"campaign spec: a table of settings (got {type(data).__name__})")
    known = {f.name for f in dataclasses.fields(CampaignSpec)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"campaign spec: unknown field(s) {unknown}; valid are {sorted(known)}")
    if "runs" not in data:
        raise ValueError("campaign spec: field 'runs' is missing: the number of runs, e.g. runs = 1000")
    kw = dict(data)
    for key in ("scenarios", "controllers", "keep_runs"):
        if key in kw:
            value = kw[key]
            kw[key] = tuple(value) if isinstance(value, list) else (value,) if isinstance(value, (str, int)) else value
    factors = kw.pop("factors", {})
    if not isinstance(factors, dict):
        raise ValueError("campaign spec: field 'factors' must be a table of name = {dist = ..., ...}")
    kw["factors"] = tuple(_factor(name, value) for name, value in _flatten(factors))
    if isinstance(kw.get("tuned"), dict):
        kw["tuned"] = {c: _tuned_point(c, v) for c, v in kw["tuned"].items()}
    return CampaignSpec(**kw)


def _tuned_point(controller, value):
    """A ``[tuned]`` entry as a point: a table as it is, a path read from its ``best.toml``."""
    if not isinstance(value, str):
        return value
    try:
        best = read_best(value)
    except ValueError as exc:
        _fail(f"tuned.{controller}", str(exc))
    if best["controller"] != controller:
        _fail(f"tuned.{controller}", f"{value} holds gains tuned for {best['controller']}, not {controller}")
    return best["point"]


def load_spec(path):
    """A :class:`CampaignSpec` from a TOML file (``ValueError`` naming the file and field).

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.
    """
    try:
        text = open(path, encoding="utf-8").read()
    except OSError as exc:
        raise ValueError(f"campaign spec {path}: cannot read it ({exc.strerror})") from None
    try:
        return parse_spec(text)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def _flatten(table, prefix=""):
    # TOML reads `model.mass = {...}` as nested tables; a factor is a table with "dist"
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and "dist" not in value and value:
            yield from _flatten(value, name + ".")
        else:
            yield name, value


def _factor(name, value):
    if not isinstance(value, dict):
        raise ValueError(f"factors.{name!r}: a table like {{dist = \"uniform\", low = 0.7, high = 1.3}} "
                         f"(got {value!r})")
    params = dict(value)
    dist = params.pop("dist", None)
    return Factor(name, dist, params)


def _fail(field_name, message):
    raise ValueError(f"campaign spec: field '{field_name}': {message}")


def _validate(spec):
    def integer(name, low, high, hint):
        v = getattr(spec, name)
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
            _fail(name, f"an integer {low} .. {high:,} (got {v!r}){hint}")

    integer("runs", 1, MAX_RUNS, "; split a larger study into campaigns of different seeds")
    integer("seed", 0, INT64_MAX, "")
    integer("batch", 1, MAX_RUNS, "")
    integer("keep_worst", 0, 1000, "")
    batches = -(-spec.runs // spec.batch)
    if batches > MAX_BATCHES:
        _fail("batch", f"{spec.runs:,} runs in batches of {spec.batch} are {batches:,} result files, more than "
                       f"{MAX_BATCHES:,}; set batch = {-(-spec.runs // MAX_BATCHES)} or more")
    if not isinstance(spec.name, str) or not spec.name:
        _fail("name", f"a non-empty string (got {spec.name!r})")
    valid_scenarios = sorted(SCENARIOS) + sorted(EXTENSIONS)
    for key, valid in (("scenarios", valid_scenarios), ("controllers", controller_names() + list(LEARNED))):
        values = getattr(spec, key)
        if not isinstance(values, tuple) or not values:
            _fail(key, f"a non-empty list, of {valid}")
        for v in values:
            if key == "controllers" and isinstance(v, str) and ":" in v:
                try:
                    get_controller(v)               # a user's package.module:factory
                except ValueError as exc:
                    _fail(key, str(exc))
            elif v not in valid:
                _fail(key, f"unknown {v!r}; choose among {valid}")
        if len(set(values)) != len(values):
            _fail(key, f"each at most once (got {list(values)})")
    for key in ("duration", "dt"):
        v = getattr(spec, key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0):
            _fail(key, f"a positive number of seconds, or leave it out for the scenario's (got {v!r})")
    _validate_steps(spec)
    for key, valid in (("feedback", FEEDBACKS), ("estimator", ESTIMATOR_KINDS), ("allocation", ALLOCATIONS),
                       ("method", METHODS)):
        if getattr(spec, key) not in valid:
            _fail(key, f"one of {list(valid)} (got {getattr(spec, key)!r})")
    if spec.keep_by not in METRIC_COLUMNS:
        _fail("keep_by", f"one of {list(METRIC_COLUMNS)} (got {spec.keep_by!r})")
    for r in spec.keep_runs:
        if isinstance(r, bool) or not isinstance(r, int) or not 0 <= r < spec.runs:
            _fail("keep_runs", f"run numbers 0..{spec.runs - 1} (got {r!r})")
    for key in ("success_band", "success_by"):
        v = getattr(spec, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            _fail(key, f"a positive number (got {v!r})")
    if not isinstance(spec.factors, tuple) or not all(isinstance(f, Factor) for f in spec.factors):
        _fail("factors", "a tuple of Factor")
    names = [f.name for f in spec.factors]
    if len(set(names)) != len(names):
        _fail("factors", f"each quantity at most once (got {names})")
    if spec.feedback == "truth" and "sensors.seed" in names:
        _fail("factors", "'sensors.seed' varies the sensors, which feedback = \"truth\" does not read")
    for f in spec.factors:
        _validate_factor_range(spec, f)
    if not isinstance(spec.gains, dict):
        _fail("gains", "a table {controller = {field = value}}")
    for controller, overrides in spec.gains.items():
        if controller not in spec.controllers:
            _fail(f"gains.{controller}", f"not one of the campaign's controllers {list(spec.controllers)}")
        if get_controller(controller).gains_type is not Gains:
            takes = [c for c in controller_names() if get_controller(c).gains_type is Gains]
            _fail(f"gains.{controller}", f"Gains fields apply to {' and '.join(takes)} only; "
                                         f"give {controller} a point of its gain space instead: [tuned] {controller} "
                                         f"= {{bandwidth = 1.5}}, or the path of its best.toml")
        if not isinstance(overrides, dict):
            _fail(f"gains.{controller}", f"a table of Gains fields {list(_GAIN_FIELDS)}")
        bad = sorted(set(overrides) - set(_GAIN_FIELDS))
        if bad:
            _fail(f"gains.{controller}", f"unknown field(s) {bad}; valid are {list(_GAIN_FIELDS)}")
        try:
            Gains(**overrides)
        except (TypeError, ValueError) as exc:
            _fail(f"gains.{controller}", str(exc))
    if not isinstance(spec.tuned, dict):
        _fail("tuned", "a table {controller = {parameter = value}} or {controller = \"best.toml\"}")
    for controller, point in spec.tuned.items():
        if controller not in spec.controllers:
            _fail(f"tuned.{controller}", f"not one of the campaign's controllers {list(spec.controllers)}")
        if controller in spec.gains:
            _fail(f"tuned.{controller}", f"{controller} has [gains] too: give one of the two")
        if not isinstance(point, dict):
            _fail(f"tuned.{controller}", f"a table of its gain space's parameters (got {point!r}; a best.toml path "
                                         "is read by parse_spec and load_spec, and in a TOML spec)")
        try:
            get_controller(controller).check_point(point)
        except ValueError as exc:
            _fail(f"tuned.{controller}", str(exc))


def _scenario_timing(spec):
    """``{scenario: (duration, dt)}`` (s) of the spec's runs."""
    out = {}
    for name in spec.scenarios:
        base = get_scenario(name)
        out[name] = (base.duration if spec.duration is None else float(spec.duration),
                     base.Ts if spec.dt is None else float(spec.dt))
    return out


def _validate_steps(spec):
    for name, (duration, dt) in _scenario_timing(spec).items():
        steps = duration / dt
        where = "duration" if spec.duration is not None else "dt"
        if steps > MAX_STEPS:
            _fail(where, f"the {name} runs would have {steps:.3g} steps of dt = {dt:g} s in {duration:g} s, more than "
                         f"{MAX_STEPS:,} (each step's states are kept in memory); shorten duration or raise dt")
        if steps < MIN_STEPS:
            _fail(where, f"the {name} runs would have {steps:.3g} steps of dt = {dt:g} s in {duration:g} s, fewer "
                         f"than {MIN_STEPS}; lengthen duration or lower dt")


@functools.cache
def _n_thrusters(vehicle):
    return load_vehicle(vehicle).n_thrusters


def _factor_bounds(f):
    """The smallest and largest value a numeric factor can draw (None for ``normal``, unbounded)."""
    p = f.kwargs
    if f.dist == "fixed":
        return p["value"], p["value"]
    if f.dist == "choice":
        return min(p["values"]), max(p["values"])
    if f.dist == "normal":
        return None
    return p["low"], p["high"]


def _validate_factor_range(spec, f):
    """Integer factors within int64 and their quantity; thrusters within every vehicle; fault
    onsets within every run.
    """
    if f.name not in ("sensors.seed", "fault.thruster", "fault.at"):
        return
    where = f"factors.{f.name}"
    bounds = _factor_bounds(f)
    if bounds is None:
        _fail(where, "a normal draw is unbounded; use dist = \"truncnormal\" (with low and high), \"uniform\", "
                     "\"choice\" or \"fixed\"")
    low, high = bounds
    if f.name == "fault.at":
        for name, (duration, _) in _scenario_timing(spec).items():
            if not 0.0 <= low <= high <= duration:
                _fail(where, f"the fault's onset must fall within the {name} run, 0 .. {duration:g} s (this factor "
                             f"draws {low:g} .. {high:g} s)")
        return
    values = (f.kwargs["value"],) if f.dist == "fixed" else f.kwargs.get("values", ())
    if any(isinstance(v, float) and not v.is_integer() for v in values):
        _fail(where, f"whole numbers (got {list(values)})")
    lo, hi = round(low), round(high)
    if f.name == "sensors.seed":
        if not 0 <= lo <= hi <= INT64_MAX:
            _fail(where, f"seeds 0 .. {INT64_MAX} (2**63 - 1), what a results column holds (this factor draws "
                         f"{lo} .. {hi})")
        return
    for name in spec.scenarios:
        vehicle = get_scenario(name).vehicle
        n = _n_thrusters(vehicle)
        if not 1 <= lo <= hi <= n:
            _fail(where, f"thruster numbers 1..{n}, as in the {name} scenario's vehicle file ({vehicle}); this "
                         f"factor draws {lo} .. {hi}")


def example_spec():
    """The paper's comparison generalised: ANITSMC against APISM on the line, each term of the
    controller's model off by up to 30% (mass with its trim, inertia, added mass, both dampings,
    the net buoyancy) and its centre of gravity by up to 1 cm, the disturbance 0.5 to 2 times
    the paper's, the start spread around the paper's, 1,000 runs (500 draws, each flown by both
    controllers).
    """
    model = {f"model.{term}": Factor(f"model.{term}", "uniform", low=0.7, high=1.3)
             for term in ("mass", "inertia", "added_mass", "linear_damping", "quadratic_damping", "net_buoyancy")}
    model["model.cg_z"] = Factor("model.cg_z", "uniform", low=-0.01, high=0.01)
    start = {f"initial.{axis}": Factor(f"initial.{axis}", "normal", mean=0.0, std=0.2) for axis in "xyz"}
    start["initial.yaw"] = Factor("initial.yaw", "truncnormal", mean=0.0, std=10.0, low=-30.0, high=30.0)
    return CampaignSpec(
        name="paper-line-robustness", runs=1000, seed=20261214, scenarios=("line",),
        controllers=("anitsmc", "apism"),
        factors=tuple(model.values()) + (Factor("disturbance.amplitude", "uniform", low=0.5, high=2.0),)
        + tuple(start.values()))


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def _toml_key(k):
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)


def _toml(d):
    """TOML of a dict of plain values, with its nested tables (``gains``, ``factors``) last."""
    lines = ["# auvtrack campaign: auvtrack campaign THIS.toml --out DIR"]
    tables = {k: v for k, v in d.items() if isinstance(v, dict)}
    for k, v in d.items():
        if k not in tables:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, table in tables.items():
        lines.append("")
        if k == "factors":
            lines.append("# quantity = { dist = uniform | normal | truncnormal | choice | fixed, its parameters }")
        lines.append(f"[{_toml_key(k)}]")
        for name, v in table.items():
            lines.append(f"{_toml_key(name)} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"
