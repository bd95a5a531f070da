"""The paper's Fig. 2: reference, controller, allocator, thrusters, plant and disturbance,
wired by signal name with ``control.interconnect``."""

import control as ct
import numpy as np

from ..plant import auv_plant, signal_labels, thrusters as thruster_block
from .allocator import allocator as allocator_block
from .disturbance import disturbance as disturbance_block, paper_disturbance

__all__ = ["closed_loop", "initial_state", "LOGGED_SIGNALS"]

#: Signals the closed loop exposes as outputs, where a block produces them.
LOGGED_SIGNALS = ("eta", "nu", "eta_d", "eta_d_dot", "tau_c", "u", "tau", "tau_d",
                  "eta_m", "nu_m", "eta_hat", "nu_hat")


def closed_loop(vehicle, controller, reference, dt=0, *, disturbance=paper_disturbance,
                allocator=None, thrusters=None, plant=None, substeps=1, extra=(), name="closed_loop"):
    """Wire the paper's Fig. 2 by signal name.

    Every block argument may be replaced by any block with the same signals; the others are
    built for ``vehicle`` with the given ``dt``. ``plant`` may also be a block that stands for
    ``thrusters + plant`` (input ``u``, outputs ``eta``, ``nu``, such as a MAVLink link): pass
    ``thrusters=False`` then.

    Parameters
    ----------
    vehicle : Vehicle
        The true vehicle (plant, thrusters, allocation matrix).
    controller : control.NonlinearIOSystem
        Inputs ``eta, nu, eta_d, eta_d_dot, eta_d_ddot``; output ``tau_c`` (e.g.
        :func:`~auvtrack.anitsmc`).
    reference : control.NonlinearIOSystem
        Outputs ``eta_d, eta_d_dot, eta_d_ddot`` (see :mod:`auvtrack.reference`).
    dt : float, optional
        0: continuous diagram; ``Ts``: every block sampled at ``Ts`` (a digital controller
        with zero-order hold, RK4 plant). All given blocks must share this ``dt``.
    disturbance : callable or control.NonlinearIOSystem or None, optional
        ``tau_d(t)`` as a function or a block; None for no disturbance.
    allocator, thrusters, plant : control.NonlinearIOSystem, optional
        Replacements for the default blocks; ``thrusters=False`` leaves the thrusters out.
    substeps : int, optional
        RK4 steps per sample of the default sampled plant.
    extra : sequence of control.NonlinearIOSystem, optional
        Further blocks (sensors, an estimator, ...).
    name : str, optional

    Returns
    -------
    control.InterconnectedSystem
        No external inputs; outputs are the signals of :data:`LOGGED_SIGNALS` that the
        blocks produce, named as the signals (``eta[0]``, ..., ``u[7]``, ...).
    """
    from .disturbance import no_disturbance

    if allocator is None:
        allocator = allocator_block(vehicle, dt=dt)
    if thrusters is None:
        thrusters = thruster_block(vehicle, dt=dt)
    if plant is None:
        plant = auv_plant(vehicle, dt=dt, substeps=substeps)
    if disturbance is None:
        disturbance = no_disturbance
    if callable(disturbance) and not isinstance(disturbance, ct.InputOutputSystem):
        disturbance = disturbance_block(disturbance, dt=dt)

    blocks = [reference, controller, allocator]
    if thrusters is not False:
        blocks.append(thrusters)
    blocks.append(plant)
    if "tau_d[0]" in plant.input_labels:
        blocks.append(disturbance)
    blocks.extend(extra)
    for b in blocks:
        if b.dt != dt and not (dt == 0 and b.dt == 0):
            raise ValueError(f"block '{b.name}' has dt = {b.dt}, the diagram dt = {dt}: build every "
                             "block with the same dt (python-control cannot mix continuous and sampled blocks)")

    produced = {lab.split("[")[0]: [] for b in blocks for lab in b.output_labels}
    for b in blocks:
        for lab in b.output_labels:
            produced[lab.split("[")[0]].append(lab)
    consumed = {lab for b in blocks for lab in b.input_labels}
    missing = sorted({lab.split("[")[0] for lab in consumed} - set(produced))
    if missing:
        raise ValueError(f"closed_loop: no block produces {missing}; add a block with those outputs")
    outlist = [s for s in LOGGED_SIGNALS if s in produced]
    outputs = [lab for s in outlist for lab in produced[s]]
    return ct.interconnect(blocks, inplist=[], outlist=outlist, outputs=outputs, name=name)


def initial_state(loop, **block_states):
    """The diagram's initial state from the blocks' own, by block name.

    Parameters
    ----------
    loop : control.InterconnectedSystem
    **block_states : array_like
        ``plant=[eta0, nu0]``, ``controller=xc0``, ...; blocks not named start at zero.

    Returns
    -------
    x0 : ndarray, shape (loop.nstates,)
    """
    names = {b.name for b in loop.syslist}
    unknown = set(block_states) - names
    if unknown:
        raise ValueError(f"initial_state: no block named {sorted(unknown)} in the diagram (blocks: {sorted(names)})")
    parts = []
    for b in loop.syslist:
        x = np.zeros(b.nstates) if b.name not in block_states else np.asarray(block_states[b.name], float).ravel()
        if x.shape != (b.nstates,):
            raise ValueError(f"initial_state: block '{b.name}' has {b.nstates} states (got {x.size})")
        parts.append(x)
    return np.concatenate(parts) if parts else np.zeros(0)
