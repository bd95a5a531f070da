"""Run one closed-loop experiment of a scenario: build its diagram, simulate it, log its signals."""

import dataclasses
import functools

import numpy as np

from ..blocks import (
    allocator,
    closed_loop,
    current,
    get_controller,
    initial_state,
)
from ..blocks import estimator as make_estimator
from ..blocks import sensors as make_sensors
from ..blocks.control.anitsmc import add_sliding_signals
from ..blocks.diagram import loop_blocks
from ..blocks.guidance.reference import reference_block
from ..blocks.navigation.estimators import ESTIMATORS
from ..blocks.navigation.inertial_navigation import inertial_navigation
from ..links import ardusub_link, mavlink_link
from ..plant import Vehicle, auv_plant, load_vehicle, thrusters
from ..plant.propulsion import thrust_limits, thruster_health
from ..sim import simulate
from .scenarios import get_scenario

__all__ = ["Run", "Loop", "build_loop", "run", "record_run", "add_sliding_signals", "FEEDBACKS", "ESTIMATOR_KINDS",
           "LINK_PROTOCOLS"]


@dataclasses.dataclass
class Run:
    """The time series of one run and what it was.

    Attributes
    ----------
    scenario, controller, feedback : str
    dt : float
        Controller sample time (s); 0 for the continuous loop.
    t : ndarray, shape (N,)
    signals : dict of str -> ndarray, shape (k, N)
        ``eta``, ``nu``, ``eta_d``, ``eta_d_dot``, ``tau_c``, ``u``, ``tau``, ``tau_d``,
        ``nu_tilde`` (eq. 36), ``s`` (eq. 37), ``z_eta``, ``z_nu``, ``lam``.
    u_max, u_min : ndarray
        Upper and lower thrust limits (N), for the saturation measure.
    wall_s : float
        Wall time of the simulation (s).
    options : dict
    compile_s : float
        Wall time spent before it compiling (or loading) the compiled loop (s); 0 if none.
    method : str
        The :func:`~auvtrack.sim.simulate` method that ran it.
    """

    scenario: str
    controller: str
    feedback: str
    dt: float
    t: np.ndarray
    signals: dict
    u_max: np.ndarray
    u_min: np.ndarray
    wall_s: float
    options: dict
    compile_s: float = 0.0
    method: str = ""


def _rows_key(idx):
    """``idx`` as a slice when its rows are consecutive, else as an index array."""
    if len(idx) and list(idx) == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return np.array(idx, dtype=np.intp)


@functools.lru_cache(maxsize=32)
def _rows_by_signal(labels):
    """The rows of each signal ``name`` among ``labels`` (``name[i]``), worked out once per diagram."""
    rows = {}
    for i, lab in enumerate(labels):
        rows.setdefault(lab.split("[")[0], []).append(i)
    return {name: _rows_key(idx) for name, idx in rows.items()}


@functools.lru_cache(maxsize=32)
def _rows_of_block(labels, name):
    return _rows_key([i for i, lab in enumerate(labels) if lab.startswith(name + "_") or lab.startswith(name + ".")])


def _take_rows(a, rows):
    """``a[rows]`` as a new C-ordered array, whatever ``a``'s layout (the compiled loop's series
    are transposes of one row per step: read them along their rows).
    """
    if a.flags.f_contiguous and not a.flags.c_contiguous:
        return np.ascontiguousarray(a.T[:, rows].T)
    return a[rows].copy() if isinstance(rows, slice) else a[rows]


def _block_states(loop, xs, name):
    return _take_rows(xs, _rows_of_block(tuple(loop.state_labels), name))


FEEDBACKS = ("truth", "raw", "kf")
#: The estimators of ``feedback="kf"``: filterpy's UKF, EKF and linear KF on the controller's
#: model (:func:`~auvtrack.estimator`), or the IMU-driven inertial filter
#: (:func:`~auvtrack.blocks.navigation.ins.ins_estimator`).
ESTIMATOR_KINDS = ESTIMATORS + ("ins",)


@dataclasses.dataclass
class Loop:
    """A scenario's closed loop, ready to simulate: the diagram, its initial state and parts.

    Attributes
    ----------
    system : control.InterconnectedSystem or None
        The diagram; None when the blocks were not wired (``build_loop(..., wire=False)``).
    x0 : ndarray
        Its initial state.
    controller : Block
        The controller block (its law in ``controller.parameters["law"]``).
    vehicle : Vehicle
        The vehicle the plant simulates.
    link : Block or None
        The MAVLink link standing for thrusters and plant, if the loop flies over one.
    blocks : list
        The diagram's blocks, in its order.
    """

    system: object
    x0: np.ndarray
    controller: object
    vehicle: object
    link: object = None
    blocks: list = dataclasses.field(default_factory=list)


#: How the allocator meets the thrusters' limits and faults: the paper's pseudo-inverse clipped,
#: blind to faults ("naive"), or the constrained allocation told each thruster's health.
ALLOCATIONS = ("naive", "fault_aware")
#: The link's protocols (``link_options["protocol"]``): auvtrack's own (:func:`~auvtrack.links.mavlink_link`)
#: or ArduSub's (:func:`~auvtrack.links.ardusub_link`).
LINK_PROTOCOLS = ("auvtrack", "ardusub")


def build_loop(scenario="line", controller="anitsmc", dt=None, zero_s=False, gains=None, feedback="truth",
               estimator_kind="ukf", seed=0, link_address=None, link_options=None, allocation="naive",
               nominal=None, wire=True):
    """The closed loop of a scenario and its initial state (the parameters as :func:`run`).

    Parameters
    ----------
    scenario, controller, dt, zero_s, gains, feedback, estimator_kind, seed, link_address, link_options, allocation
        As :func:`run`.
    nominal : Vehicle, optional
        The controller's model; None: the scenario's vehicle scaled by its model factor.
    wire : bool, optional
        False: the blocks and the initial state only, not the diagram (``system`` None): what a
        campaign's run hands to its case's compiled loop.

    Returns
    -------
    Loop
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    desc = get_controller(controller)
    dt = sc.Ts if dt is None else float(dt)
    if gains is None and desc.takes(sc.gains):
        gains = sc.gains                 # the scenario's gains are of its type: ANITSMC's Table 1
    vehicle = sc.vehicle if isinstance(sc.vehicle, Vehicle) else load_vehicle(sc.vehicle)
    if feedback not in FEEDBACKS:
        raise ValueError(f"unknown feedback {feedback!r}; choose one of {FEEDBACKS}")
    if feedback != "truth" and dt == 0:
        raise ValueError("noisy feedback needs a sampled loop (dt > 0)")
    nominal = vehicle.scaled(sc.model_factor) if nominal is None else nominal
    if zero_s and "zero_s" not in desc.options:
        raise ValueError(f"controller {desc.name}: has no sliding manifold to start on (zero_s); its options are "
                         f"{list(desc.options) or 'none'}")
    ctrl = desc.build(nominal, gains, dt=dt, **({"zero_s": zero_s} if "zero_s" in desc.options else {}))
    ref = reference_block(sc.trajectory, dt=dt)
    sens = est = plant = None
    extra = []
    if estimator_kind not in ESTIMATOR_KINDS:
        raise ValueError(f"unknown estimator {estimator_kind!r}; choose one of {ESTIMATOR_KINDS}")
    if feedback != "truth" and not (feedback == "kf" and estimator_kind == "ins"):
        sens = make_sensors(dt=dt, seed=seed, faults=sc.sensor_faults)
    if feedback == "kf" and estimator_kind == "ins":
        # the inertial filter: an IMU on the plant's acceleration drives it, the sensors aid it
        sens, imu_block, est = inertial_navigation(dt, seed=seed, faults=sc.sensor_faults)
        extra.append(imu_block)
        plant = auv_plant(vehicle, dt, substeps=sc.substeps, current=sc.current is not None, acceleration=True)
    elif feedback == "kf":
        est = make_estimator(nominal, dt=dt, kind=estimator_kind, bias_std=None if estimator_kind == "kf" else 0.5)
    link_block = None
    if link_address is not None:
        options = dict(link_options or {})
        protocol = options.pop("protocol", "auvtrack")
        if protocol not in LINK_PROTOCOLS:
            raise ValueError(f"unknown link protocol {protocol!r}; choose one of {LINK_PROTOCOLS}")
        link_block = (ardusub_link if protocol == "ardusub" else mavlink_link)(vehicle, link_address, dt, **options)
    if allocation not in ALLOCATIONS:
        raise ValueError(f"unknown allocation {allocation!r}; choose one of {ALLOCATIONS}")
    thr = alloc = water = None
    if sc.faults or sc.thruster_dynamics:
        if dt == 0:
            raise ValueError(f"scenario {sc.name!r}: thruster dynamics and faults need a sampled loop (dt > 0)")
        thr = thrusters(vehicle, dt, dynamics=sc.thruster_dynamics, faults=sc.faults)
    if allocation == "fault_aware":
        alloc = allocator(vehicle, dt, saturation="constrained", fault_aware=bool(sc.faults),
                          dynamics=sc.thruster_dynamics)
        if sc.faults:
            extra.append(thruster_health(vehicle, dt, sc.faults))       # the allocator is told
    if sc.current is not None:
        water = current(dt=dt, speed=sc.current[0], direction_deg=sc.current[1])
    parts = dict(disturbance=sc.disturbance, substeps=sc.substeps, sensors=sens, estimator=est,
                 plant=link_block if link_block is not None else plant, current=water, allocator=alloc,
                 thrusters=False if link_block is not None else thr, extra=extra)
    loop = closed_loop(vehicle, ctrl, ref, dt=dt, **parts) if wire else None
    blocks = list(loop.syslist) if wire else loop_blocks(vehicle, ctrl, ref, dt=dt, **parts)
    x_vehicle = np.concatenate((np.array(sc.eta0, float), np.array(sc.nu0, float)))
    asked = {}
    if link_block is not None:
        try:
            x_vehicle = link_block.initial_state()    # the vehicle's own state at its time 0, asked once
        except Exception:
            link_block.parameters["link"].close()
            raise
        asked[link_block.name] = x_vehicle
    if sc.controller_start and desc.start_state is not None:    # else its block's own start
        asked["controller"] = desc.start_state(ctrl, x_vehicle, sc.trajectory(0.0))
    x0 = initial_state(blocks, x_vehicle, **asked)

    return Loop(loop, x0, ctrl, vehicle, link_block, blocks)


def run(scenario="line", controller="anitsmc", dt=None, duration=None, zero_s=False, gains=None,
        progress=None, rtol=1e-6, atol=1e-8, feedback="truth", estimator_kind="ukf", seed=0,
        link_address=None, link_options=None, method="auto", allocation="naive", nominal=None):
    """Simulate one scenario with one controller.

    Parameters
    ----------
    scenario : str or Scenario
    controller : str or Controller
        A name of the registry (:func:`~auvtrack.get_controller`: shipped, an entry
        point's, or ``package.module:factory``), or a descriptor.
    dt : float, optional
        Controller (and diagram) sample time (s); None: the scenario's; 0: the continuous loop,
        integrated by ``solve_ivp`` (RK45 with ``rtol``, ``atol``).
    duration : float, optional
        Run length (s); None: the scenario's.
    zero_s : bool, optional
        Start on the manifold, ``s(0) = 0`` (not the paper's set-up; a controller with the
        option ``zero_s`` only).
    gains : optional
        Of the controller's gains type; None: the scenario's gains when they are of its type
        (ANITSMC's and APISM's :class:`~auvtrack.Gains`), else its defaults for the model.
    progress : callable, optional
        ``progress(k, N)`` for sampled runs.
    rtol, atol : float, optional
        ``solve_ivp``'s tolerances for the continuous loop (``dt=0``).
    feedback : {"truth", "raw", "kf"}
        What the controller reads: the true state (the paper), the default sensors' raw
        measurements (each channel holding its last sample), or their estimate.
    estimator_kind : {"ukf", "ekf", "kf", "ins"}
        The estimator of ``feedback="kf"`` (``ESTIMATOR_KINDS``).
    seed : int
        The sensors' noise seed.
    link_address : str, optional
        ``udpout:HOST:PORT`` of a lockstep vehicle endpoint (``auvtrack serve``, started with
        the scenario's initial state and ``dt``): the MAVLink link stands for
        ``thrusters + plant`` and the run's ``feedback`` is ``"sitl"``.
    link_options : dict, optional
        Passed to :func:`~auvtrack.links.mavlink_link`, or, with ``"protocol": "ardusub"``, to
        :func:`~auvtrack.links.ardusub_link` (e.g. ``{"protocol": "ardusub", "command":
        "thrusters"}``).
    method : str, optional
        The :func:`~auvtrack.sim.simulate` method; "auto" (default) runs the compiled loop where
        every block has a kernel. All sampled methods give the same numbers.
    allocation : {"naive", "fault_aware"}
        :data:`ALLOCATIONS`.
    nominal : Vehicle, optional
        The controller's model; None: the scenario's vehicle scaled by its ``model_factor``
        (the paper's 20% lighter model). A campaign's model error per term comes in here
        (:meth:`~auvtrack.plant.Vehicle.with_model_error`).

    Returns
    -------
    Run
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    dt = sc.Ts if dt is None else float(dt)
    T = sc.duration if duration is None else float(duration)
    built = build_loop(sc, controller, dt=dt, zero_s=zero_s, gains=gains, feedback=feedback,
                       estimator_kind=estimator_kind, seed=seed, link_address=link_address,
                       link_options=link_options, allocation=allocation, nominal=nominal)
    step = dt if dt > 0 else sc.Ts
    t = np.arange(0.0, T + step / 2, step)
    try:
        resp = simulate(built.system, t, 0, built.x0, method=method, progress=progress if dt > 0 else None,
                        solve_ivp_kwargs=None if dt > 0 else {"rtol": rtol, "atol": atol})
    finally:
        if built.link is not None:
            built.link.parameters["link"].close()
    return record_run(built, sc, controller, feedback, dt, t, resp.outputs, resp.states, resp.wall_s,
                      compile_s=resp.compile_s, method=resp.method, allocation=allocation, zero_s=zero_s)


def record_run(built, sc, controller, feedback, dt, t, outputs, states, wall_s, compile_s=0.0, method="",
               allocation="naive", zero_s=False, full=True):
    """The :class:`Run` of a simulated loop: its logged signals, (36)-(37) and its limits.

    Parameters
    ----------
    built : Loop
        What :func:`build_loop` gave; its ``system`` names the outputs and states (a diagram of
        the same shape as the blocks', for blocks that were not wired).
    sc : Scenario
    controller, feedback : str
    dt : float
    t : ndarray, shape (N,)
    outputs, states : ndarray
        The loop's outputs and states at ``t`` (as ``simulate`` returns them).
    wall_s, compile_s : float
    method, allocation : str
    zero_s : bool
    full : bool, optional
        False: only the signals :func:`~auvtrack.experiments.compute_metrics` reads (not ``s``
        of (37), ``tau_c``, ``tau``, ``tau_d``, ``v_c``, ``health``).

    Returns
    -------
    Run
    """
    loop, vehicle, link_block = built.system, built.vehicle, built.link
    labels = loop.output_labels
    names = ["eta", "nu", "eta_d", "eta_d_dot", "tau_c", "u", "tau", "tau_d", "v_c", "health"]
    if not full:
        names = ["eta", "nu", "eta_d", "eta_d_dot", "u"]
    if feedback != "truth":
        names += ["eta_m", "nu_m", "eta_hat", "nu_hat"]
    rows = _rows_by_signal(tuple(labels))
    outputs = np.asarray(outputs)
    sig = {name: _take_rows(outputs, rows[name]) for name in names if name in rows}
    xs = np.asarray(states)
    xc = _block_states(loop, xs, "controller")
    desc = get_controller(controller)
    if desc.record is None:
        sig["controller_states"] = xc
    est = next((b for b in built.blocks or loop.syslist if b.name == "estimator"), None)
    if est is not None and est.parameters.get("kind") == "ins":
        # the inertial filter's state and covariance, and the IMU's true biases: its NEES
        sig["ins_state"] = _block_states(loop, xs, "estimator")
        sig["imu_bias"] = _block_states(loop, xs, "imu")
    sliding = {} if desc.record is None else desc.record(built.controller, xc, sig, full)
    if link_block is not None:
        feedback = "sitl"
        options_link = dict(link_block.parameters["link"].stats)
    else:
        options_link = {}
    # the limits the allocator works within: the constrained one uses the measured ones
    u_min, u_max = thrust_limits(vehicle, sc.thruster_dynamics and allocation == "fault_aware")
    return Run(scenario=sc.name, controller=desc.name, feedback=feedback, dt=dt, t=t, signals=sig,
               u_max=u_max, u_min=u_min, wall_s=wall_s, compile_s=compile_s, method=method,
               options={**sliding, "allocation": allocation,
                        **({"estimator": est.parameters.get("kind", "model")} if est is not None else {}),
                        **({"gate": est.parameters["gate"]} if est is not None and "gate" in est.parameters else {}),
                        **({"link": options_link} if options_link else {})})
