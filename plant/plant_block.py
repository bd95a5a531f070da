"""The 6-DOF vehicle as a python-control block (eqs. 27 and 29)."""

import control as ct
import numpy as np

from .dynamics import state_derivative
from .jit import BlockKernel, njit
from .signals import check_finite, signal_labels

__all__ = ["auv_plant", "rk4_step", "plant_step"]


def rk4_step(f, x, h, substeps=1):
    """Advance ``x_dot = f(x)`` by ``h`` with ``substeps`` classic fourth-order Runge-Kutta steps.

    Parameters
    ----------
    f : callable
        ``f(x) -> x_dot``; the input is held constant over the step (zero-order hold).
    x : ndarray
    h : float
        Total step (s).
    substeps : int

    Returns
    -------
    x_next : ndarray
    """
    dt = h / substeps
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@njit
def plant_step(model, x, tau, tau_d, h, substeps, out=None):
    """Advance the 6-DOF model (eqs. 27, 29) by ``h`` with ``substeps`` RK4 steps, inputs held.

    :func:`rk4_step` on :func:`~auvtrack.plant.dynamics.state_derivative`, in one compiled call
    that allocates its stages once.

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
        Where to write ``x_next``; must not be ``x``.

    Returns
    -------
    x_next : ndarray, shape (12,)
    """
    if out is None:
        out = np.empty(12)
    out[:] = x
    dt = h / substeps
    k = np.empty((4, 12))                  # k1..k4
    stage = np.empty(12)
    for _ in range(substeps):
        stage[:] = out
        for j in range(4):                 # one call site: compiled once, not four times
            state_derivative(model, stage, tau, tau_d, k[j])
            if j < 3:
                a = dt if j == 2 else 0.5 * dt
                for i in range(12):
                    stage[i] = out[i] + a * k[j, i]
        for i in range(12):
            out[i] = out[i] + (dt / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    return out


@njit
def _plant_output(t, x, u, p):
    return x.copy()                                     # the outputs are the states


@njit
def _plant_update(t, x, u, p):
    return plant_step(p[0], x, u[:6], u[6:], p[1], p[2])


def auv_plant(vehicle, dt=0, substeps=1, name="plant"):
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

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``tau[0..5]`` (N, N m, delivered by the thrusters) and ``tau_d[0..5]``
        (disturbance, entering as ``M nu_dot + ... + tau_d = tau``); states and outputs
        ``eta[0..5]`` (m, rad) and ``nu[0..5]`` (m/s, rad/s).

    Raises
    ------
    ValueError
        At simulation time, if an input or the state is NaN or inf, or pitch reaches +-90 deg.
    """
    if dt < 0 or not np.isfinite(dt):
        raise ValueError(f"dt must be 0 (continuous) or a positive sample time (got {dt!r})")
    substeps = int(substeps)
    if substeps < 1:
        raise ValueError(f"substeps must be a positive integer (got {substeps})")

    model = vehicle.model

    def checked(x, u):
        check_finite(name, "input [tau, tau_d]", u)
        check_finite(name, "state [eta, nu]", x)

    if dt == 0:
        def update(t, x, u, params):
            checked(x, u)
            return state_derivative(model, x, u[:6], u[6:])
    else:
        kernel = BlockKernel(_plant_output, _plant_update, (model, float(dt), substeps))

        def update(t, x, u, params):
            checked(x, u)
            return _plant_update(t, x, u, kernel.params)

    def output(t, x, u, params):
        return x

    states = signal_labels("eta", 6) + signal_labels("nu", 6)
    sys = ct.nlsys(update, output, inputs=signal_labels("tau", 6) + signal_labels("tau_d", 6),
                   outputs=states, states=states, dt=dt, name=name)
    sys.direct_feedthrough = False  # the output is the state (read by auvtrack.stepper)
    if dt:
        sys.kernel = kernel
    return sys
