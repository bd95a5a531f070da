"""The pilot input that makes ArduSub's mixer give a body wrench: its forward path inverted.

ArduSub's MANUAL mode (``ArduSub/mode_manual.cpp``) hands the six RC channels' normalised inputs
(``RC_Channel::norm_input``) to the frame's mixer (``AP_Motors6DOF``), which writes each motor's
PWM; the thruster turns the PWM into thrust by its curve. :class:`WrenchAxes` runs that path
forwards for any pilot input (:meth:`WrenchAxes.thrust`, :meth:`WrenchAxes.wrench`) and inverts
it: the RC channels whose mix gives a wrench ``tau`` (:meth:`WrenchAxes.channels`).

The inverse has three steps:

1. :meth:`WrenchAxes.demand`: the axes ``a`` that give ``tau`` exactly with nothing saturated: the
   mixer's rows ``R`` (thruster x axis), ``pwm = 1500 + 400 R a`` and the thrust curve extended
   beyond its ends with its end slopes, solved by Newton's method on the piecewise-linear map
   (in the dead band, where the curve is flat, the Jacobian takes the curve's smallest non-zero
   slope, so the iteration steps out of it);
2. :meth:`WrenchAxes.saturate`: ArduSub's own saturation of that demand, which the RC channels
   cannot carry (they stop at +-1): ``output_armed_stabilizing_vectored_6dof`` divides the
   roll-pitch-throttle part and the yaw-forward-lateral part of the motor outputs each by its
   largest magnitude when that exceeds 1; the link sends the demand already so divided, which
   ArduSub mixes to the same outputs;
3. :meth:`WrenchAxes.channels`: whole-microsecond PWM, the best of the roundings up and down of
   each channel (the one whose forward wrench is nearest the saturated demand's).
"""

import numpy as np

from ..plant.ardupilot import AXES, PWM_STOP, require_ardupilot
from ..plant.ardusub_pilot import RC_MAX, RC_MIN, channels_for_axes, pilot_thrust

__all__ = ["WrenchAxes"]

_RPT = np.array([AXES.index(a) for a in ("roll", "pitch", "throttle")])    # the mixer's two parts
_YFL = np.array([AXES.index(a) for a in ("yaw", "forward", "lateral")])
_NEWTON_STEPS, _NEWTON_TOL, _BACKTRACKS = 60, 1e-12, 20


class WrenchAxes:
    """A vehicle's ArduSub pilot input and the body wrench it gives, both ways.

    Parameters
    ----------
    vehicle : Vehicle
        With an ``[ardupilot]`` table (frame, motor map, thrust curve) whose mixer can give every
        body wrench (``ValueError`` otherwise).

    Attributes
    ----------
    rows : ndarray, shape (n, 6)
        Per thruster, its motor's mixer factors (``AXES`` order).
    B : ndarray, shape (6, n)
        The vehicle's thrust configuration: wrench (N, N m) per thrust (N).
    scale : ndarray, shape (6,)
        The largest wrench magnitude per degree of freedom (N, N m): every thruster at full thrust
        with the sign that adds; the error weights of the rounding.
    """

    def __init__(self, vehicle):
        self.frame = require_ardupilot(vehicle)
        self.rows = self.frame.factors[self.frame.motors - 1]
        self.B = np.asarray(vehicle.B, float)
        curve = self.frame.curve
        self._pwm, self._thrust = np.asarray(curve.pwm, float), np.asarray(curve.thrust, float)
        slopes = np.diff(self._thrust) / np.diff(self._pwm)
        self._end_slopes = slopes[0], slopes[-1]
        self._floor_slope = float(slopes[slopes > 0].min())
        full = np.maximum(np.abs(self._thrust[0]), np.abs(self._thrust[-1]))
        self.scale = np.abs(self.B).sum(axis=1) * full
        self._signs = self.frame.directions
        self._gain = self.B @ (self._signs[:, None] * self._floor_slope * 400.0 * self.rows)
        if np.linalg.matrix_rank(self._gain) < 6:
            raise ValueError(f"vehicle {vehicle.name!r}: its ArduSub frame's mixer cannot give every body wrench "
                             "(B R is singular): fly it with command='thrusters'")
        self._last = None             # the last demand: the next solve starts from it

    # -- the forward path -----------------------------------------------------------------------

    def thrust(self, channels):
        """Each thruster's thrust (N, along its direction) for RC channels 1..6 (us), as ArduSub's
        MANUAL mode mixes them (``auvtrack.plant.ardusub_pilot.pilot_thrust``, motor ``n`` on
        servo output ``n``).

        Parameters
        ----------
        channels : array_like of int, shape (6,) or (k, 6)
            RC PWM of channels 1..6 (us): pitch, roll, throttle, yaw, forward, lateral.

        Returns
        -------
        ndarray, shape (n,) or (k, n)
        """
        pwm = np.atleast_2d(np.asarray(channels))
        out = np.array([pilot_thrust(self.frame, row) for row in pwm])
        return out[0] if np.ndim(channels) == 1 else out

    def wrench(self, channels):
        """The body wrench (N, N m) that RC channels 1..6 (us) give, ``B`` times :meth:`thrust`.

        Parameters
        ----------
        channels : array_like of int, shape (6,) or (k, 6)
            RC PWM of channels 1..6 (us).

        Returns
        -------
        ndarray, shape (6,) or (k, 6)
        """
        return self.thrust(channels) @ self.B.T

    def continuous_wrench(self, axes, extended=False):
        """The wrench (N, N m) of axes ``a`` (``AXES`` order) mixed without saturation, rounding or
        truncation: ``B`` times the curve at ``1500 + 400 R a``.

        Parameters
        ----------
        axes : array_like, shape (6,)
            The pilot axes (1 = full).
        extended : bool
            Extend the curve beyond its ends with its end slopes (the unsaturated demand).

        Returns
        -------
        ndarray, shape (6,)
        """
        return self.B @ (self._signs * self._curve(PWM_STOP + 400.0 * (self.rows @ axes), extended))

    def _curve(self, pwm, extended):
        thrust = np.interp(pwm, self._pwm, self._thrust)
        if extended:
            low, high = self._pwm[0], self._pwm[-1]
            thrust = (thrust + np.where(pwm < low, (pwm - low) * self._end_slopes[0], 0.0)
                      + np.where(pwm > high, (pwm - high) * self._end_slopes[1], 0.0))
        return thrust

    def _slope(self, pwm):
        k = np.clip(np.searchsorted(self._pwm, pwm, side="right") - 1, 0, len(self._pwm) - 2)
        slope = (self._thrust[k + 1] - self._thrust[k]) / (self._pwm[k + 1] - self._pwm[k])
        return np.maximum(slope, self._floor_slope)

    # -- the inverse ----------------------------------------------------------------------------

    def demand(self, tau):
        """The axes (``AXES`` order, unbounded) that give ``tau`` with nothing saturated: the
        extended curve's exact preimage (Newton's method).

        Parameters
        ----------
        tau : array_like, shape (6,)
            Body wrench (N, N m).

        Returns
        -------
        ndarray, shape (6,)

        Raises
        ------
        ValueError
            If ``tau`` is not finite.
        """
        tau = np.asarray(tau, float)
        if not np.all(np.isfinite(tau)):
            raise ValueError(f"the wrench must be finite (got {tau.tolist()})")
        best, best_size = None, np.inf
        for a in self._starts(tau):
            a, size = self._newton(a, tau)
            if size < best_size:
                best, best_size = a, size
            if size <= _NEWTON_TOL:
                break
        self._last = best
        return best

    def _starts(self, tau):
        """Where Newton's method starts: the last demand, then the linear mixes at the curve's
        steepest and at its flattest slope (a start that stalls in a dead band is left for the next).
        """
        if self._last is not None:
            yield self._last
        for slope in (self._end_slopes[1], self._floor_slope):
            yield np.linalg.solve(self._gain * (slope / self._floor_slope), tau)

    def _newton(self, a, tau):
        """Newton's method from ``a`` with halved steps: the axes and their residual's size."""
        residual = tau - self.continuous_wrench(a, extended=True)
        size = np.linalg.norm(residual / self.scale)
        for _ in range(_NEWTON_STEPS):
            if size <= _NEWTON_TOL:
                break
            pwm = PWM_STOP + 400.0 * (self.rows @ a)
            jac = self.B @ ((self._signs * self._slope(pwm) * 400.0)[:, None] * self.rows)
            step = np.linalg.solve(jac, residual)
            for _ in range(_BACKTRACKS):             # halve the step until the residual shrinks ...
                trial = tau - self.continuous_wrench(a + step, extended=True)
                trial_size = np.linalg.norm(trial / self.scale)
                if trial_size < size:
                    break
                step = step / 2.0
            else:
                break                                # ... or stop: the nearest the mix comes from here
            a, residual, size = a + step, trial, trial_size
        return a, size

    @staticmethod
    def saturate(axes, rows):
        """ArduSub's saturation of a demand, as axes the RC channels carry: the roll-pitch-throttle
        and the yaw-forward-lateral axes each divided by the largest motor output of their part
        when it exceeds 1 (``output_armed_stabilizing_vectored_6dof``).

        Parameters
        ----------
        axes : array_like, shape (6,)
            A demand (``AXES`` order).
        rows : ndarray, shape (m, 6)
            The mixer's factors.

        Returns
        -------
        ndarray, shape (6,)
            Each in [-1, 1].
        """
        a = np.array(axes, float)
        for part in (_RPT, _YFL):
            largest = np.abs(rows[:, part] @ a[part]).max()
            if largest > 1.0:
                a[part] /= largest
        return np.clip(a, -1.0, 1.0)

    def channels(self, tau):
        """RC channels 1..6 (whole us) whose ArduSub mix gives ``tau``, saturated as ArduSub
        saturates: :meth:`demand`, :meth:`saturate`, then each channel's pulse
        (``auvtrack.plant.ardusub_pilot.channels_for_axes``) rounded to the nearest us.

        Parameters
        ----------
        tau : array_like, shape (6,)
            Body wrench (N, N m).

        Returns
        -------
        ndarray of int, shape (6,)
            Pitch, roll, throttle, yaw, forward, lateral (ArduSub's channels 1..6).
        """
        axes = self.saturate(self.demand(tau), self.frame.factors)
        return np.clip(np.rint(channels_for_axes(axes)), RC_MIN, RC_MAX).astype(np.int64)
