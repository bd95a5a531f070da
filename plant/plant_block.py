"""The 6-DOF vehicle as a python-control block (eqs. 27 and 29)."""

from typing import NamedTuple

import numpy as np

from ..core.block import Block, BlockKernel
from ..core.integrators import rk4_step
from ..core.jit import kernel_array, njit
from ..core.signals import check_finite, signal_labels
from .dynamics import Model, state_derivative
from .quaternion import (
    N_QUATERNION_STATES,
    euler_state,
    quaternion_state,
    quaternion_state_derivative,
    quaternion_step,
)

__all__ = ["auv_plant", "plant_step", "PlantParams", "ATTITUDES"]

#: The plant's attitude representations (the ``attitude=`` of :func:`auv_plant`).
ATTITUDES = ("euler", "quaternion")


class PlantParams(NamedTuple):
    """The sampled plant's kernel constants."""

    model: Model          # vehicle.model
    dt: float             # sample time (s)
    substeps: int         # RK4 steps per sample


@njit
def _plant_rate(t, x, args, out):
    # eq. (27), (29) as core.rk4's f(t, x, args, out), inputs held: args = (model, tau, tau_d)
    return state_derivative(args[0], x, args[1], args[2], out)


@njit
def _plant_rate_current(t, x, args, out):
    # with a current: args = (model, tau, tau_d, v_c)
    return state_derivative(args[0], x, args[1], args[2], out, args[3])


def plant_step(model, x, tau, tau_d, h, substeps, out=None, v_c=None):
    """Advance the 6-DOF model (eqs. 27, 29) by ``h`` with ``substeps`` RK4 steps, inputs held.

    :func:`auvtrack.core.rk4_step` on :func:`~auvtrack.plant.dynamics.state_derivative`,
    through the sampled plant block's own compiled update, so that a script stepping the
    model by hand runs (and compiles) exactly what :func:`auv_plant` runs.

    Parameters
    ----------
    model : Model
        ``vehicle.model``.
    x : ndarray, shape (12,)
        ``[eta, nu]``.
    tau, tau_d : ndarray, shape (6,)
        Control and disturbance forces (N, N m), held over the step.
    h : float
        Step (s).
    substeps : int
    out : ndarray, shape (12,), optional
        Where to write ``x_next``.
    v_c : ndarray, shape (3,), optional
        Ocean current in NED (m/s), held (``current_force_balance``).

    Returns
    -------
    x_next : ndarray, shape (12,)
    """
    params = PlantParams(model, float(h), int(substeps))
    x = kernel_array(x)
    if v_c is None:
        x_next = _plant_update(0.0, x, np.concatenate((tau, tau_d)).astype(float), params)
    else:
        x_next = _plant_update_current(0.0, x, np.concatenate((tau, tau_d, v_c)).astype(float), params)
    if out is None:
        return x_next
    out[:] = x_next
    return out


@njit
def _plant_output(t, x, u, p):
    return x.copy()                                     # the outputs are the states


@njit
def _plant_output_acceleration(t, x, u, p):
    # [eta, nu, nu_dot]: the states, and the acceleration (29) under the inputs of this instant
    out = np.empty(18)
    out[:12] = x
    out[12:] = state_derivative(p.model, x, u[:6], u[6:12])[6:]
    return out


@njit
def _plant_output_acceleration_current(t, x, u, p):
    # the same in a current (inputs [tau, tau_d, v_c]): a kernel of its own, for the reason below
    out = np.empty(18)
    out[:12] = x
    out[12:] = state_derivative(p.model, x, u[:6], u[6:12], None, u[12:15])[6:]
    return out


# A kernel for each right-hand side rather than one with a branch on v_c: inlined into a loop
# (state_derivative is njit(inline="loops")), both branches would be compiled before numba
# knows which one runs, and each holds the whole model, so the loop would take twice as long.
@njit
def _plant_update(t, x, u, p):
    return rk4_step(_plant_rate, 0.0, x, p.dt, p.substeps, (p.model, u[:6], u[6:12]), np.empty(12))


@njit
def _plant_update_current(t, x, u, p):
    return rk4_step(_plant_rate_current, 0.0, x, p.dt, p.substeps, (p.model, u[:6], u[6:12], u[12:15]),
                    np.empty(12))


@njit
def _quaternion_plant_output(t, x, u, p):
    return euler_state(x[:N_QUATERNION_STATES], x[N_QUATERNION_STATES])


@njit
def _quaternion_plant_output_acceleration(t, x, u, p):
    # [eta, nu, nu_dot]: the outputs, and the body acceleration (29) under the inputs of this instant
    out = np.empty(18)
    out[:12] = euler_state(x[:N_QUATERNION_STATES], x[N_QUATERNION_STATES])
    out[12:] = quaternion_state_derivative(p.model, x[:N_QUATERNION_STATES], u[:6], u[6:])[7:]
    return out


@njit
def _quaternion_plant_update(t, x, u, p):
    out = np.empty(N_QUATERNION_STATES + 1)
    quaternion_step(p.model, x[:N_QUATERNION_STATES], u[:6], u[6:], p.dt, p.substeps, out[:N_QUATERNION_STATES])
    out[N_QUATERNION_STATES] = euler_state(out[:N_QUATERNION_STATES], x[N_QUATERNION_STATES])[5]
    return out


def auv_plant(vehicle, dt=0, substeps=1, name="plant", attitude="euler", current=False, acceleration=False):
    """The vehicle's 6-DOF dynamics as a block.

    Parameters
    ----------
    vehicle : Vehicle
    dt : float, optional
        0 for the continuous block; the sample time (s) for a sampled block that integrates
        the continuous dynamics with fixed-step RK4, inputs held over the sample.
    substeps : int, optional
        RK4 steps per sample of the sampled block.
    name : str, optional
    attitude : {"euler", "quaternion"}, optional
        The state's attitude: the paper's ZYX Euler angles (eq. 27), singular at pitch +-90 deg,
        or a unit quaternion (``auvtrack.plant.quaternion``), which has no singularity and
        needs a sampled block (it is renormalised after every RK4 step).
    current : bool, optional
        Also inputs ``v_c[0..2]``, the ocean current in NED (m/s): added mass and damping act on
        the velocity relative to the water (Fossen 2021, sec. 10.3;
        ``current_force_balance``). Euler attitude only.
    acceleration : bool, optional
        Also outputs ``nu_dot[0..5]`` (m/s^2, rad/s^2), the body acceleration of eq. (29) under
        this instant's inputs, for an IMU (:func:`auvtrack.blocks.imu`). The block then has
        direct feedthrough.

    Returns
    -------
    Block
        Inputs ``tau[0..5]`` (N, N m, delivered by the thrusters) and ``tau_d[0..5]``
        (disturbance, entering as ``M nu_dot + ... + tau_d = tau``); outputs ``eta[0..5]``
        (m, rad) and ``nu[0..5]`` (m/s, rad/s); no feedthrough. Euler: the states are the
        outputs. Quaternion: the states are ``pos[0..2]`` (m), ``quat[0..3]``, ``nu[0..5]``
        and ``psi`` (rad, the continuous heading, so the output's ``psi`` keeps counting
        turns as the Euler plant's does); ``eta`` is computed from them. Its
        ``parameters``: ``vehicle``, ``substeps``, ``attitude``. Its
        ``initial_state(vehicle_state)`` is ``vehicle_state`` (``[eta, nu]``) in the block's
        own state.

    Raises
    ------
    ValueError
        At simulation time, if an input or the state is NaN or inf, or (Euler) pitch reaches
        +-90 deg.
    """
    if dt < 0 or not np.isfinite(dt):
        raise ValueError(f"dt must be 0 (continuous) or a positive sample time (got {dt!r})")
    substeps = int(substeps)
    if substeps < 1:
        raise ValueError(f"substeps must be a positive integer (got {substeps})")
    if attitude not in ATTITUDES:
        raise ValueError(f"attitude must be one of {ATTITUDES} (got {attitude!r})")
    if attitude == "quaternion":
        if current:
            raise ValueError("current=True needs attitude='euler' (the quaternion plant has no current inputs)")
        return _quaternion_plant(vehicle, float(dt), substeps, name, bool(acceleration))

    model = vehicle.model

    def checked(x, u):
        check_finite(name, "input [tau, tau_d, v_c]" if current else "input [tau, tau_d]", u)
        check_finite(name, "state [eta, nu]", x)

    kernel = None
    step = _plant_update_current if current else _plant_update
    acceleration_output = _plant_output_acceleration_current if current else _plant_output_acceleration

    def rate(x, u):
        # eq. (29) as direct callers call it: with v_c only in a current (numba compiles one
        # kernel per argument types, and an explicit None is a type of its own)
        if current:
            return state_derivative(model, x, u[:6], u[6:12], None, u[12:15])
        return state_derivative(model, x, u[:6], u[6:12])

    if dt == 0:
        def update(t, x, u, params):
            checked(x, u)
            return rate(x, u)
    else:
        kernel = BlockKernel(acceleration_output if acceleration else _plant_output, step,
                             PlantParams(model, float(dt), substeps))

        def update(t, x, u, params):
            checked(x, u)
            return step(float(t), x, u, kernel.params)   # float: an int t would compile the kernel again

    def output(t, x, u, params):
        if not acceleration:
            return x
        checked(x, u)
        if dt:
            return acceleration_output(float(t), x, u, kernel.params)
        return np.r_[x, rate(x, u)[6:]]

    def initial_state(vehicle_state, reference):
        return np.zeros(12) if vehicle_state is None else vehicle_state

    states = signal_labels("eta", 6) + signal_labels("nu", 6)
    inputs = signal_labels("tau", 6) + signal_labels("tau_d", 6) + (signal_labels("v_c", 3) if current else [])
    outputs = states + (signal_labels("nu_dot", 6) if acceleration else [])
    return Block(update, output, inputs=inputs,
                 outputs=outputs, states=states, dt=dt, name=name, direct_feedthrough=bool(acceleration),
                 kernel=kernel,
                 parameters={"vehicle": vehicle, "substeps": substeps, "attitude": "euler", "current": current,
                             "acceleration": acceleration},
                 initial_state=initial_state)


def _quaternion_plant(vehicle, dt, substeps, name, acceleration):
    # auv_plant(attitude="quaternion"): the block around plant.quaternion's step
    if dt == 0:
        raise ValueError("attitude='quaternion' needs a sampled plant (dt > 0): the quaternion is "
                         "renormalised after every RK4 step")
    output_kernel = _quaternion_plant_output_acceleration if acceleration else _quaternion_plant_output
    kernel = BlockKernel(output_kernel, _quaternion_plant_update, PlantParams(vehicle.model, dt, substeps))

    def update(t, x, u, params):
        check_finite(name, "input [tau, tau_d]", u)
        check_finite(name, "state [pos, quat, nu, psi]", x)
        return _quaternion_plant_update(float(t), kernel_array(x), kernel_array(u), kernel.params)

    def output(t, x, u, params):
        if acceleration:
            check_finite(name, "input [tau, tau_d]", u)
        return output_kernel(float(t), kernel_array(x), kernel_array(u), kernel.params)

    def initial_state(vehicle_state, reference):
        x12 = np.zeros(12) if vehicle_state is None else np.asarray(vehicle_state, dtype=float)
        return np.append(quaternion_state(x12), x12[5])

    outputs = signal_labels("eta", 6) + signal_labels("nu", 6) + (signal_labels("nu_dot", 6) if acceleration else [])
    states = signal_labels("pos", 3) + signal_labels("quat", 4) + signal_labels("nu", 6) + ["psi"]
    return Block(update, output, inputs=signal_labels("tau", 6) + signal_labels("tau_d", 6), outputs=outputs,
                 states=states, dt=dt, name=name, direct_feedthrough=acceleration, kernel=kernel,
                 parameters={"vehicle": vehicle, "substeps": substeps, "attitude": "quaternion",
                             "acceleration": acceleration},
                 initial_state=initial_state)
