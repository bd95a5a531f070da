"""The vehicle's own navigation: what its onboard autopilot flies on and what it reports.

``"truth"``: the simulated state itself. ``"ins"``: the vehicle's sensors (the aiding suite
and an IMU sampled every physics step, on the true state and acceleration) and the DVL-aided
inertial filter on them (:func:`~auvtrack.blocks.navigation.inertial_navigation.inertial_navigation`),
stepped once a physics step by the blocks' compiled kernels, the functions the in-process
compiled loop runs (the filter's kernel is checked against filterpy's filter step by step).
"""

import numpy as np

from ..blocks.navigation.inertial_navigation import inertial_navigation
from ..blocks.navigation.ins_layout import POSITION, QUATERNION, RATE, VELOCITY
from ..core.block import initial_state_of
from ..plant.quaternion import quaternion_rotation

__all__ = ["NAVIGATIONS", "InertialNavigation"]

#: The navigation an endpoint can fly on.
NAVIGATIONS = ("ins", "truth")
_NO_INPUT = np.zeros(18)       # the filter's input when only its output is asked for


class InertialNavigation:
    """Sensors, IMU and inertial filter, stepped with the vehicle.

    Parameters
    ----------
    dt : float
        The physics step (s): the IMU's sample time and the filter's.
    seed : int, optional
        The sensors' and the IMU's noise.

    Attributes
    ----------
    blocks : tuple of Block
        The sensors, the IMU and the filter (their ``initial_state`` and kernels are used).
    """

    def __init__(self, dt, seed=0):
        self.dt, self.seed = float(dt), seed
        self.blocks = inertial_navigation(self.dt, seed=seed, imu_rate_hz=1.0 / self.dt)
        self._kernels = [b.kernel for b in self.blocks]
        # compile (or load) the kernels now, not at the vehicle's first step
        self.start(np.zeros(12))
        self.estimate(0.0)
        self.step(0.0, np.zeros(12), np.zeros(6))
        self.states = None

    def start(self, state):
        """Start at the vehicle's ``[eta, nu]`` (12,): the filter there, the IMU's biases drawn."""
        state = np.asarray(state, float)
        self.states = [np.asarray(initial_state_of(b, state), float) for b in self.blocks]

    def estimate(self, t):
        """The filter's ``[eta_hat, nu_hat]`` (12,) at vehicle time ``t`` (s), before this step's aiding."""
        k = self._kernels[2]
        return k.output(t, self.states[2], _NO_INPUT, k.params)        # (no feedthrough: it reads none)

    def pose(self):
        """The estimate as the endpoint's state is kept: ``[p, q, nu]`` (13,), ``q`` body to NED."""
        x = self.states[2]
        q = x[QUATERNION]
        return np.concatenate((x[POSITION], q, quaternion_rotation(q).T @ x[VELOCITY], x[RATE]))

    def step(self, t, state, nu_dot):
        """Sample the sensors on the true ``[eta, nu]`` and ``nu_dot`` (the body acceleration,
        m/s^2, rad/s^2) at ``t`` and advance the filter to the next step.
        """
        sens, imu, ins = self._kernels
        xs, xi, xf = self.states
        truth = np.asarray(state, float)
        with_acc = np.concatenate((truth, nu_dot))
        measured = np.concatenate((sens.output(t, xs, truth, sens.params), imu.output(t, xi, with_acc, imu.params)))
        self.states = [sens.update(t, xs, truth, sens.params), imu.update(t, xi, with_acc, imu.params),
                       ins.update(t, xf, measured, ins.params)]
