"""``simulate()``: ``control.input_output_response``, with a choice of how to compute it.

The same arguments, names, aliases and semantics as python-control 0.10's
``input_output_response`` (``timepts``/``T``, ``inputs``/``U`` as an array or a list of pieces,
``initial_state``/``X0`` zero-padded with python-control's warning, ``params``,
``evaluation_times``/``t_eval``, ``return_states``/``return_x``, ``squeeze``, ``transpose``,
``solve_ivp_method``, ``solve_ivp_kwargs``, a list of systems, ``dt=None`` treated as continuous),
and the same result: a ``control.TimeResponseData`` with ``params``, plus ``method`` (the one that
ran), ``method_note`` (why, for ``"auto"``) and ``compile_s``.

The methods, one row each in :data:`METHODS` (scipy's ``solve_ivp(method=...)`` pattern):

============  ====================================================================================
"diagram"     ``control.input_output_response`` itself: the reference.
"stepper"     sampled systems: each block's python-control ``_out`` and ``_rhs`` once per step, in
              the order :class:`~auvtrack.sim.plan.Plan` worked out once.
"fused"       sampled systems: the same plan, calling each block's ``outfcn``/``updfcn`` directly.
"compiled"    sampled systems whose blocks all have kernels: one numba loop
              (:mod:`auvtrack.sim.compiled`).
"solve_ivp"   continuous systems: ``scipy.integrate.solve_ivp`` over the plan's right-hand side,
              with python-control's defaults (RK45, scipy's tolerances).
"auto"        "compiled" where it can run exactly, else "fused" (sampled), "solve_ivp"
              (continuous); ``method_note`` says which and why.
============  ====================================================================================

Every method gives ``input_output_response``'s answer (bit for bit where the arithmetic is
the same; see ``tests/conformance``) or refuses with an error naming the block and why. The
one deliberate difference: a NaN or inf in one signal reaches only the inputs wired to it
(python-control's dense connection products spread it to all; see :mod:`auvtrack.sim.plan`).
"""

import time
import warnings

import control as ct
import numpy as np
import scipy.integrate
from control.config import _process_kwargs, _process_param
from control.nlsys import _process_vector_argument
from control.nlsys import input_output_response as _input_output_response
from control.timeresp import TimeResponseData, TimeResponseList, _check_convert_array, _timeresp_aliases

from .compiled import compiled_loop, missing_kernels
from .plan import AlgebraicLoopError, MethodError, Plan

__all__ = ["simulate", "METHODS", "MethodError", "AlgebraicLoopError"]


def _ufun(T, U):
    """python-control's input interpolation (``nlsys.input_output_response``): ``ufun(t)`` at one
    time, and ``ufun.at(times)`` at many in one NumPy expression, element by element the same
    arithmetic (so the same bits), without a Python call per step.
    """
    def at(times):
        times = np.asarray(times, dtype=float)
        idx = np.clip(np.searchsorted(T, times, side='left'), 1, len(T) - 1)
        dt = (times - T[idx - 1]) / (T[idx] - T[idx - 1])
        return U[..., idx - 1] * (1. - dt) + U[..., idx] * dt

    def ufun(t):
        return at(t)

    ufun.at = at
    return ufun


def _sampled_times(sys, T, t_eval):
    # python-control's checks of the sampled time vector
    if t_eval is None:
        t_eval = np.arange(T[0], T[1] + sys.dt, sys.dt)
    dt = t_eval[1] - t_eval[0]
    if not np.allclose(t_eval[1:] - t_eval[:-1], dt):
        raise ValueError("parameter `t_eval`: time values must be equally spaced")
    if sys.dt is not True and not np.isclose(dt, sys.dt):
        raise ValueError("Time steps `T` must be equal to sampling time")
    return np.asarray(t_eval, dtype=float)


def _drive(plan, t_eval, x, ufun, progress, noutputs):
    """The fixed-step loop of "stepper" and "fused": outputs, then the update, once a step."""
    N = len(t_eval)
    X, Y = np.empty((x.size, N)), np.empty((noutputs, N))
    Uo = ufun.at(t_eval).reshape(plan.n_ext, N)
    every = max(1, N // 100)
    for k, t in enumerate(t_eval):
        X[:, k] = x
        Y[:, k] = plan.system_outputs(plan.outputs(t, x, Uo[:, k]))
        x = plan.advance(t, x)
        if progress is not None and (k % every == 0 or k == N - 1):
            progress(k + 1, N)
    return X, Y, Uo


def _outputs_at(plan, times, states, ufun, noutputs):
    """The inputs and the system's outputs at ``times``, the states there given (columns)."""
    U = ufun.at(times).reshape(plan.n_ext, len(times))
    Y = np.zeros((noutputs, len(times)))
    for i, t in enumerate(times):
        Y[:, i] = plan.system_outputs(plan.outputs(t, states[:, i], U[:, i]))
    return U, Y


def _run_plan(direct):
    def run(sys, T, t_eval, X0, ufun, noutputs, options):
        plan = Plan(sys, direct=direct, ninputs=options["ninputs"], noutputs=noutputs, nstates=X0.size)
        t_eval = _sampled_times(sys, T, t_eval)
        X, Y, U = _drive(plan, t_eval, X0, ufun, options["progress"], noutputs)
        return X, Y, U, {"time": t_eval}
    return run


def _run_compiled(sys, T, t_eval, X0, ufun, noutputs, options):
    t_eval = _sampled_times(sys, T, t_eval)
    U = ufun.at(t_eval).reshape(-1, len(t_eval))
    start = time.perf_counter()
    run = compiled_loop(sys, Plan(sys, direct=True))
    compile_s = time.perf_counter() - start
    X, Y = run(t_eval, X0, U, options["progress"])
    return X, Y, U, {"compile_s": compile_s, "replayed_from": run.replayed_from, "time": t_eval}


def _run_solve_ivp(sys, T, t_eval, X0, ufun, noutputs, options):
    plan = Plan(sys, direct=False, ninputs=options["ninputs"], noutputs=noutputs, nstates=X0.size)

    def rhs(t, x):
        plan.outputs(t, x, ufun(t))
        return plan.advance(t, x)

    soln = scipy.integrate.solve_ivp(rhs, (T[0], T[-1]), X0, t_eval=t_eval, vectorized=False,
                                     **options["solve_ivp_kwargs"])
    message = None
    if not soln.success:
        message = "solve_ivp failed: " + soln.message
        if not options["ignore_errors"]:
            raise RuntimeError(message)
    U, Y = _outputs_at(plan, soln.t, soln.y, ufun, noutputs)
    return soln.y, Y, U, {"success": soln.success, "message": message, "time": soln.t}


#: The methods: name -> (runs on, how it runs). See the module's docstring.
METHODS = {
    "stepper": ("sampled", _run_plan(direct=False)),
    "fused": ("sampled", _run_plan(direct=True)),
    "compiled": ("sampled", _run_compiled),
    "solve_ivp": ("continuous", _run_solve_ivp),
}


def _auto(sys):
    """The method "auto" picks for ``sys`` and why."""
    if ct.isctime(sys):
        return "solve_ivp", "continuous system: solve_ivp"
    why = missing_kernels(sys)
    if not why:
        return "compiled", "every block has a kernel: compiled"
    return "fused", "fused (Python): " + "; ".join(why)


def simulate(sys, timepts=None, inputs=0., initial_state=0., *, method="auto", params=None, ignore_errors=False,
             transpose=False, return_states=False, squeeze=None, solve_ivp_kwargs=None, evaluation_times='T',
             progress=None, **kwargs):
    """Simulate a python-control system: ``control.input_output_response``, by ``method``.

    Parameters
    ----------
    sys : control.NonlinearIOSystem or list of them
    timepts (or T) : array_like
        Time points at which the input is defined, evenly spaced (s).
    inputs (or U) : array_like, list or number, optional
        As python-control: an array ``(ninputs, N)``, a number, or a list of pieces each
        broadcast to the time vector.
    initial_state (or X0) : array_like, list or number, optional
        Zero-padded, with python-control's warning when the last given value is not zero.
    method : {"auto", "diagram", "stepper", "fused", "compiled", "solve_ivp"}, optional
        How to compute it (the module's table).
    params : dict, optional
        As python-control: passed to the blocks' functions.
    evaluation_times (or t_eval), return_states (or return_x), squeeze, transpose
        As python-control.
    solve_ivp_method : str, optional
        ``solve_ivp``'s method (default ``"RK45"``), for continuous systems.
    solve_ivp_kwargs : dict, optional
        More ``solve_ivp`` keywords (``rtol``, ``atol``, ``max_step``, ...).
    ignore_errors : bool, optional
        As python-control: a failed ``solve_ivp`` sets ``success = False`` instead of raising.
    progress : callable, optional
        ``progress(k, N)``, about every 1% of the steps of a sampled run.

    Returns
    -------
    control.TimeResponseData or control.TimeResponseList
        python-control's response, plus ``method``, ``method_note`` and ``compile_s`` (s; for
        "compiled" also ``replayed_from``: the step from which a run that met an error or a
        non-finite state went on in Python to report it, or None).

    Raises
    ------
    MethodError
        If ``method`` cannot run this system exactly (naming the block and why).
    AlgebraicLoopError
        If blocks with feedthrough feed each other and do not settle.
    """
    if method != "diagram" and method != "auto" and method not in METHODS:
        raise ValueError(f"simulate: method must be one of {['auto', 'diagram', *METHODS]} (got {method!r})")
    if method == "diagram":
        start = time.perf_counter()
        resp = _input_output_response(
            sys, timepts, inputs, initial_state, params=params, ignore_errors=ignore_errors, transpose=transpose,
            return_states=return_states, squeeze=squeeze, solve_ivp_kwargs=solve_ivp_kwargs,
            evaluation_times=evaluation_times, **kwargs)
        for r in (resp if isinstance(resp, TimeResponseList) else [resp]):
            r.method, r.method_note, r.compile_s = "diagram", "control.input_output_response", 0.0
            r.wall_s = time.perf_counter() - start
        return resp

    # python-control's keyword processing, as input_output_response does it
    _process_kwargs(kwargs, _timeresp_aliases)
    T = _process_param('timepts', timepts, kwargs, _timeresp_aliases)
    U = _process_param('inputs', inputs, kwargs, _timeresp_aliases, sigval=0.)
    X0 = _process_param('initial_state', initial_state, kwargs, _timeresp_aliases, sigval=0.)
    return_x = _process_param('return_states', return_states, kwargs, _timeresp_aliases, sigval=False)
    t_eval = _process_param('evaluation_times', evaluation_times, kwargs, _timeresp_aliases, sigval='T')
    solve_ivp_kwargs = solve_ivp_kwargs.copy() if solve_ivp_kwargs else {}
    if kwargs.get('solve_ivp_method', None):
        solve_ivp_kwargs['method'] = kwargs.pop('solve_ivp_method')
    if solve_ivp_kwargs.get('method', None) is None:
        solve_ivp_kwargs['method'] = 'RK45'
    if kwargs:
        raise TypeError("unrecognized keyword(s): ", str(kwargs))

    if isinstance(sys, (list, tuple)):
        return TimeResponseList([
            simulate(s, timepts=T, inputs=U, initial_state=X0, method=method, params=params, transpose=transpose,
                     return_states=return_x, squeeze=squeeze, evaluation_times=t_eval,
                     solve_ivp_kwargs=solve_ivp_kwargs, ignore_errors=ignore_errors, progress=progress)
            for s in sys])
    if not isinstance(sys, ct.NonlinearIOSystem):
        raise TypeError("System of type ", type(sys), " not valid")

    T = np.asarray(T, dtype=float) if not isinstance(T, np.ndarray) else T
    ntimepts = len(T)
    if solve_ivp_kwargs.get('t_eval'):
        if isinstance(t_eval, str) and t_eval == 'T':
            t_eval = solve_ivp_kwargs.pop('t_eval')
        else:
            raise ValueError("t_eval specified more than once")
    if isinstance(t_eval, str) and t_eval == 'T':
        t_eval = T

    if isinstance(U, (tuple, list)) and len(U) != ntimepts:       # a list of pieces
        pieces = []
        for i, u in enumerate(U):
            u = np.array(u)
            if u.ndim == 0 or (u.ndim == 1 and u.shape[0] != T.shape[0]):
                u = np.outer(u, np.ones_like(T))
            elif not ((u.ndim == 1 and u.shape[0] == T.shape[0]) or (u.ndim == 2 and u.shape[1] == T.shape[0])):
                raise ValueError(f"Input element {i} has inconsistent shape")
            pieces.append(u)
        U = np.vstack(pieces)
    if sys.ninputs is None:
        ninputs = (U.shape[0] if U.size > 1 else U.size) if isinstance(U, np.ndarray) else 1
    else:
        ninputs = sys.ninputs
    legal_shapes = [(ntimepts,), (1, ntimepts)] if ninputs is None or ninputs == 1 else [(ninputs, ntimepts)]
    U = _check_convert_array(U, legal_shapes, 'Parameter `U`: ', squeeze=False)
    U = U.reshape(-1, ntimepts)
    X0, nstates = _process_vector_argument(X0, "X0", sys.nstates)
    X0 = np.asarray(X0, dtype=float).reshape(-1) if nstates else np.zeros(0)
    sys._update_params(params)

    if sys.outfcn is None and not isinstance(sys, ct.InterconnectedSystem):
        noutputs = nstates if sys.noutputs is None else sys.noutputs
    elif isinstance(sys, ct.InterconnectedSystem):
        noutputs = sys.noutputs
    else:
        noutputs = np.shape(sys._out(T[0], X0, U[:, 0]))[0]
    if sys.noutputs is not None and sys.noutputs != noutputs:
        raise RuntimeError(f"inconsistent size of outputs; system specified {sys.noutputs}, "
                           f"output function returned {noutputs}")
    ufun = _ufun(T, U)

    note = None
    if method == "auto":
        method, note = _auto(sys)
    runs_on, runner = METHODS[method]
    if runs_on == "sampled" and not ct.isdtime(sys, strict=True):
        raise MethodError(f"simulate(method={method!r}): system '{sys.name}' is continuous (dt = {sys.dt}); "
                          "use method='solve_ivp' (or 'auto')")
    if runs_on == "continuous" and not ct.isctime(sys):
        raise MethodError(f"simulate(method={method!r}): system '{sys.name}' is sampled (dt = {sys.dt}); "
                          "use method='stepper', 'fused' or 'compiled' (or 'auto')")

    start = time.perf_counter()
    if sys.nstates == 0:                        # static: outputs at the evaluation times only
        if t_eval is None:
            warnings.warn("t_eval set to None, but no dynamics; using T instead", stacklevel=1)   # as python-control
            t_eval = T
        extra = {}
        if method == "compiled":
            _, y, u, extra = _run_compiled(sys, T, t_eval, X0, ufun, noutputs,
                                           {"progress": progress, "ninputs": ninputs})
        else:
            plan = Plan(sys, direct=(method != "stepper"), ninputs=ninputs, noutputs=noutputs)
            u, y = _outputs_at(plan, t_eval, np.zeros((0, len(t_eval))), ufun, noutputs)
        resp = TimeResponseData(
            t_eval, y, None, u, issiso=sys.issiso(), output_labels=sys.output_labels,
            input_labels=sys.input_labels, title="Input/output response for " + sys.name, sysname=sys.name,
            transpose=transpose, return_x=return_x, squeeze=squeeze)
    else:
        options = {"progress": progress, "solve_ivp_kwargs": solve_ivp_kwargs, "ignore_errors": ignore_errors,
                   "ninputs": ninputs}
        X, Y, Uo, extra = runner(sys, T, t_eval, X0, ufun, noutputs, options)
        times = extra.pop("time")
        resp = TimeResponseData(
            times, Y, X, Uo, params=params, issiso=sys.issiso(), output_labels=sys.output_labels,
            input_labels=sys.input_labels, state_labels=sys.state_labels, sysname=sys.name,
            title="Input/output response for " + sys.name, transpose=transpose, return_x=return_x,
            squeeze=squeeze, success=extra.pop("success", True), message=extra.pop("message", None))
    resp.method, resp.method_note = method, note or method
    resp.compile_s = extra.get("compile_s", 0.0)
    resp.replayed_from = extra.get("replayed_from")
    resp.wall_s = time.perf_counter() - start - resp.compile_s
    return resp
