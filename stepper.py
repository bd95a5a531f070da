"""A fixed-step driver for sampled python-control systems: ``input_output_response`` without
the repeated sweeps.

``control.input_output_response`` computes an interconnection's signals twice per step, each
time sweeping every block's output function until the inputs stop changing (one sweep per
feedthrough level, plus one). :func:`sampled_response` orders the blocks once, from the
interconnection's own ``connect_map``, and evaluates each block's output and update exactly
once per step. The arithmetic per block is the same, so the result equals
``input_output_response``'s to rounding.

It drives python-control's own objects through their evaluation methods ``_out`` and ``_rhs``
(the ones ``input_output_response`` calls; python-control 0.10.x).
"""

import time

import control as ct
import numpy as np
from scipy import sparse

__all__ = ["sampled_response", "continuous_response", "fused_step", "fused_response", "AlgebraicLoopError",
           "has_feedthrough"]


class AlgebraicLoopError(ValueError):
    """The interconnection has a loop of blocks whose outputs depend on their inputs."""


def has_feedthrough(block, x0=None, t0=0.0):
    """Whether a block's output depends on its input.

    A block may say so itself with a boolean attribute ``direct_feedthrough`` (the auvtrack
    factories do). Otherwise: a linear system by its ``D`` matrix, a block without inputs
    never, and any other block by evaluating its output at two different inputs (output
    functions are pure, so this has no side effect); a block whose output raises at the
    probe counts as feedthrough.
    """
    flag = getattr(block, "direct_feedthrough", None)
    if flag is not None:
        return bool(flag)
    if block.ninputs == 0:
        return False
    if isinstance(block, ct.StateSpace):
        return bool(np.any(block.D))
    x = np.zeros(block.nstates) if x0 is None else np.asarray(x0, float)
    rng = np.random.default_rng(0)
    try:
        y1 = block._out(t0, x, np.zeros(block.ninputs))
        y2 = block._out(t0, x, 1e-3 * rng.standard_normal(block.ninputs))
    except Exception:  # noqa: BLE001 - any failure means "cannot tell": assume it reads its input
        return True
    return not np.array_equal(np.asarray(y1), np.asarray(y2))


class _Plan:
    """Evaluation order and index maps of one interconnection, computed once."""

    def __init__(self, sys, x0, t0):
        if isinstance(sys, ct.InterconnectedSystem):
            blocks = list(sys.syslist)
            cm, im, om = sys.connect_map, sys.input_map, sys.output_map
        else:  # a single block: its own input is its input, its output its output
            blocks = [sys]
            cm = np.zeros((sys.ninputs, sys.noutputs))
            im = np.eye(sys.ninputs)
            om = np.hstack((np.eye(sys.noutputs), np.zeros((sys.noutputs, sys.ninputs))))
        self.blocks = blocks
        self.n_out, self.n_in = cm.shape[1], cm.shape[0]
        xs, us, ys = [], [], []
        ix = iu = iy = 0
        for b in blocks:
            xs.append(slice(ix, ix + b.nstates))
            us.append(slice(iu, iu + b.ninputs))
            ys.append(slice(iy, iy + b.noutputs))
            ix, iu, iy = ix + b.nstates, iu + b.ninputs, iy + b.noutputs
        self.xs, self.us, self.ys = xs, us, ys
        # sparse, so that a NaN signal (a sensor channel with no sample) reaches only the
        # inputs it is wired to: with dense products 0 * NaN would spread it everywhere
        self.cm_rows = [sparse.csr_matrix(cm[s]) for s in us]
        self.im_rows = [sparse.csr_matrix(im[s]) for s in us]
        self.om = sparse.csr_matrix(om)
        # a block input wired by name reads exactly one output with gain 1: an index gather,
        # which gives the sparse product's numbers a tenth of the time
        self.gathers = [_selection(self.cm_rows[i]) if self.im_rows[i].nnz == 0 else None
                        for i in range(len(blocks))]
        self.out_gather = _selection(self.om)
        feed = [has_feedthrough(b, x0[xs[i]], t0) for i, b in enumerate(blocks)]
        self.order = self._order(blocks, feed, cm)
        self.no_feedthrough = [i for i in range(len(blocks)) if not feed[i]]
        self.nstates = ix
        self.stateful = [i for i, b in enumerate(blocks) if b.nstates]
        self.ylist = np.zeros(self.n_out + self.n_in)  # [block outputs, block inputs], as python-control

        # what one step touches, bound once: (index, _out, state slice, output slice, gather)
        self._out_plan = [(i, blocks[i]._out, xs[i], ys[i], self.gathers[i]) for i in self.order]
        self._late_inputs = [(i, self.gathers[i]) for i in self.no_feedthrough]
        self._upd_plan = [(i, blocks[i]._rhs, xs[i]) for i in self.stateful]
        self._inputs = [np.zeros(b.ninputs) for b in blocks]
        # the staged block inputs are needed only by system outputs that read them
        self._stage_inputs = self.out_gather is None or bool(np.any(self.out_gather >= self.n_out))

    def outputs(self, t, x, u_ext):
        """Every block's output, once, in dependency order; returns the system's outputs."""
        yout, uin = self.ylist[:self.n_out], self.ylist[self.n_out:]
        inputs = self._inputs
        for i, out, xs, ys, g in self._out_plan:
            u = yout[g] if g is not None else self._sparse_input(i, yout, u_ext)
            inputs[i] = u
            yout[ys] = out(t, x[xs], u)
        for i, g in self._late_inputs:   # inputs of blocks without feedthrough, now that every output exists
            inputs[i] = yout[g] if g is not None else self._sparse_input(i, yout, u_ext)
        if self._stage_inputs:
            for i, u in enumerate(inputs):
                uin[self.us[i]] = u
        if self.out_gather is not None:
            return self.ylist[self.out_gather]
        return self.om @ self.ylist

    def _sparse_input(self, i, yout, u_ext):
        return self.cm_rows[i] @ yout + self.im_rows[i] @ u_ext

    def advance(self, t, x):
        """Every stateful block's update (next state, or derivative if continuous), with the
        inputs of the last :meth:`outputs` call."""
        out = np.empty(self.nstates)
        inputs = self._inputs
        for i, rhs, xs in self._upd_plan:
            out[xs] = rhs(t, x[xs], inputs[i])
        return out

    def _order(self, blocks, feed, cm):
        # block j depends on block i when one of j's inputs reads one of i's outputs and j
        # passes its input through to its output; blocks without feedthrough go first.
        n = len(blocks)
        deps = {j: {i for i in range(n) if feed[j] and np.any(cm[self.us[j]][:, self.ys[i]])}
                for j in range(n)}
        order = [j for j in range(n) if not feed[j]]
        done = set(order)
        pending = [j for j in range(n) if feed[j]]
        while pending:
            ready = [j for j in pending if deps[j] <= done]
            if not ready:
                names = [blocks[j].name for j in pending]
                raise AlgebraicLoopError(
                    f"algebraic loop among blocks {names}: each one's output depends on its input "
                    "and they feed each other; break the loop with a block that has state "
                    "(a delay or a plant) or give blocks a direct_feedthrough=False attribute")
            for j in ready:
                order.append(j)
                done.add(j)
                pending.remove(j)
        return order


def _selection(m):
    """The column each row of the sparse ``m`` selects, if every row is one 1 and zeros; else None."""
    m = m.tocsr()
    if np.all(np.diff(m.indptr) == 1) and np.all(m.data == 1.0):     # (true for no rows at all)
        return m.indices.astype(np.intp)     # scipy's int32 indices make NumPy convert at each use
    return None


def _inputs(sys, U, N):
    U = np.asarray(U, dtype=float)
    if U.ndim == 0:
        U = np.full((sys.ninputs, N), float(U))
    elif U.ndim == 1 and U.size == sys.ninputs:
        U = np.repeat(U[:, None], N, axis=1)
    elif U.ndim == 1 and sys.ninputs == 1 and U.size == N:
        U = U[None, :]
    if U.shape != (sys.ninputs, N):
        raise ValueError(f"sampled_response: U must have shape ({sys.ninputs}, {N}) (got {U.shape})")
    return U


def _drive(step, T, x, noutputs, progress):
    """The fixed-step loop both sampled paths share: ``step(k, t, x) -> (y, x_next)``;
    returns the states and outputs at every ``T[k]``, calling ``progress`` every 1%."""
    N = T.size
    X = np.empty((x.size, N))
    Y = np.empty((noutputs, N))
    every = max(1, N // 100)
    for k in range(N):
        X[:, k] = x
        Y[:, k], x = step(k, T[k], x)
        if progress is not None and (k % every == 0 or k == N - 1):
            progress(k + 1, N)
    return X, Y


def sampled_response(sys, T, U=0.0, X0=0.0, params=None, progress=None):
    """Simulate a sampled (``dt > 0``) python-control system, block by block.

    The same contract as ``control.input_output_response`` for a discrete-time system: at each
    ``T[k]`` the outputs are computed from the state and input, then the state is updated;
    the result equals ``input_output_response``'s to rounding.

    Parameters
    ----------
    sys : control.NonlinearIOSystem or control.InterconnectedSystem
        Sampled, without algebraic loops.
    T : array_like, shape (N,)
        Time points, spaced by ``sys.dt``.
    U : float or array_like, shape (ninputs, N), optional
        External inputs.
    X0 : float or array_like, shape (nstates,), optional
    params : dict, optional
        Parameters passed to the blocks, as in ``input_output_response``.
    progress : callable, optional
        ``progress(k, N)``, called every 1% of the steps.

    Returns
    -------
    control.TimeResponseData
        With ``time``, ``outputs``, ``states``, ``inputs`` and the system's labels.

    Raises
    ------
    AlgebraicLoopError
        If blocks with feedthrough form a loop.
    ValueError
        If ``sys`` is continuous or ``T`` is not spaced by ``sys.dt``.
    """
    if not sys.isdtime(strict=True):
        raise ValueError(f"sampled_response: system '{sys.name}' is not sampled (dt = {sys.dt}); "
                         "use control.input_output_response for continuous systems")
    T = np.asarray(T, dtype=float)
    if T.ndim != 1 or T.size < 1:
        raise ValueError("sampled_response: T must be a 1-D array of time points")
    if sys.dt is not True and T.size > 1 and not np.allclose(np.diff(T), sys.dt):
        raise ValueError(f"sampled_response: time steps must equal the sample time {sys.dt}")
    N = T.size
    U = _inputs(sys, U, N)
    x = np.broadcast_to(np.asarray(X0, dtype=float), (sys.nstates,)).astype(float)

    sys._update_params(params or {})
    plan = _Plan(sys, x, T[0])
    def step(k, t, x):
        return plan.outputs(t, x, U[:, k]), plan.advance(t, x)

    X, Y = _drive(step, T, x, sys.noutputs, progress)

    return ct.TimeResponseData(
        T, Y, X, U, issiso=sys.issiso(), output_labels=sys.output_labels,
        input_labels=sys.input_labels, state_labels=sys.state_labels, sysname=sys.name,
        title="Sampled response of " + sys.name, success=True)


def continuous_response(sys, T, X0=0.0, params=None, method="RK45", rtol=1e-6, atol=1e-8):
    """Simulate a continuous system without external inputs: ``solve_ivp`` over a right-hand
    side that evaluates each block once (the same order as :func:`sampled_response`).

    Equals ``control.input_output_response(sys, T, 0, X0, solve_ivp_method=method,
    solve_ivp_kwargs=dict(rtol=rtol, atol=atol))`` up to the integrator's tolerance.

    Parameters
    ----------
    sys : control.InterconnectedSystem or control.NonlinearIOSystem
        Continuous (``dt = 0``), no external inputs (or inputs held at zero).
    T : array_like, shape (N,)
        Output time points (s).
    X0 : array_like, shape (nstates,)
    params : dict, optional
    method, rtol, atol
        Passed to ``scipy.integrate.solve_ivp``.

    Returns
    -------
    control.TimeResponseData
    """
    from scipy.integrate import solve_ivp

    if not sys.isctime(strict=True):
        raise ValueError(f"continuous_response: system '{sys.name}' is not continuous (dt = {sys.dt})")
    T = np.asarray(T, dtype=float)
    x0 = np.broadcast_to(np.asarray(X0, dtype=float), (sys.nstates,)).astype(float)
    sys._update_params(params or {})
    plan = _Plan(sys, x0, T[0])
    u0 = np.zeros(sys.ninputs)

    def rhs(t, x):
        plan.outputs(t, x, u0)
        return plan.advance(t, x)

    sol = solve_ivp(rhs, (T[0], T[-1]), x0, method=method, t_eval=T, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"continuous_response: solve_ivp failed: {sol.message}")
    Y = np.column_stack([plan.outputs(t, x, u0) for t, x in zip(sol.t, sol.y.T)])
    return ct.TimeResponseData(
        sol.t, Y, sol.y, np.zeros((sys.ninputs, T.size)), issiso=sys.issiso(),
        output_labels=sys.output_labels, input_labels=sys.input_labels,
        state_labels=sys.state_labels, sysname=sys.name,
        title="Continuous response of " + sys.name, success=True)


class _FusedMaps:
    """Where each block of a name-wired sampled diagram reads its inputs from, computed once."""

    def __init__(self, sys, X0, params):
        if not sys.isdtime(strict=True) or sys.ninputs:
            raise ValueError("fused_step: needs a sampled diagram without external inputs")
        x0 = np.broadcast_to(np.asarray(X0, dtype=float), (sys.nstates,)).astype(float)
        sys._update_params(params or {})
        plan = _Plan(sys, x0, 0.0)
        if any(g is None for g in plan.gathers):
            raise ValueError("fused_step: every block input must be driven by exactly one output with gain 1")
        self.plan = plan
        #: per block, the indices in the flat signal vector of its inputs (the plan's gathers)
        self.sources = plan.gathers
        #: the system's outputs, as indices in the signal vector; an output that reads a block
        #: input reads the output that drives it
        y_index = np.argmax(plan.om.toarray(), axis=1)
        from_inputs = y_index >= plan.n_out
        if np.any(from_inputs):
            input_sources = np.concatenate(self.sources)
            y_index[from_inputs] = input_sources[y_index[from_inputs] - plan.n_out]
        self.y_index = y_index


def fused_step(sys, X0=0.0, params=None):
    """One step function ``step(t, x) -> (y, x_next)`` fused from a sampled diagram's own blocks.

    The same block functions as :func:`sampled_response` (each block's ``outfcn`` and
    ``updfcn``, no second copy of any model or law), called directly, with each block's inputs
    gathered by index from one flat signal vector instead of through the connection matrices.
    It needs a diagram wired by name (every block input driven by exactly one output with gain
    1) and no external inputs.

    Parameters
    ----------
    sys : control.InterconnectedSystem
        Sampled, no external inputs, no algebraic loop.
    X0 : array_like, optional
        Used to probe feedthrough of blocks that do not declare it.
    params : dict, optional

    Returns
    -------
    step : callable
        ``step(t, x) -> (y, x_next)``, ``y`` the system's outputs at ``(t, x)``.
    """
    return _fused_step(_FusedMaps(sys, X0, params))


def _fused_step(maps):
    plan, sources, y_index = maps.plan, maps.sources, maps.y_index
    blocks = plan.blocks
    out_fns = [b.outfcn for b in blocks]
    upd_fns = [b.updfcn for b in blocks]
    prm = [b._current_params for b in blocks]
    xs, ys = plan.xs, plan.ys
    order, stateful = plan.order, plan.stateful
    n_out = plan.n_out

    def step(t, x):
        sig = np.empty(n_out)
        inputs = [None] * len(blocks)
        for i in order:
            u = sig[sources[i]]
            inputs[i] = u
            sig[ys[i]] = out_fns[i](t, x[xs[i]], u, prm[i])
        x_next = np.empty_like(x)
        for i in stateful:
            u = sig[sources[i]] if i in plan.no_feedthrough else inputs[i]
            x_next[xs[i]] = upd_fns[i](t, x[xs[i]], u, prm[i])
        return sig[y_index], x_next

    return step


def fused_response(sys, T, X0=0.0, params=None, progress=None, compiled=None):
    """:func:`sampled_response` through :func:`fused_step`: a plain loop, the same result.

    Parameters
    ----------
    sys, T, X0, params, progress
        As :func:`sampled_response` (no external inputs).
    compiled : bool, optional
        Run the loop compiled (:mod:`auvtrack.compiled`: the blocks' kernels composed into one
        numba function). None (default): when every block has a kernel and numba is there;
        True: insist (``ValueError`` saying which block has none); False: the Python loop.
        Both give the same numbers; a compiled run that meets an error or a NaN replays that
        stretch in Python, so errors name the block as they always do.

    Returns
    -------
    control.TimeResponseData
        With three more attributes: ``compiled`` (bool), ``replayed_from`` (the step from
        which a compiled run went on in Python, or None) and ``compile_s`` (wall time spent
        compiling or loading the compiled loop before it ran, s).
    """
    from .compiled import compiled_loop_of, missing_kernels

    T = np.asarray(T, dtype=float)
    x = np.broadcast_to(np.asarray(X0, dtype=float), (sys.nstates,)).astype(float)
    N = T.size
    maps = _FusedMaps(sys, x, params)
    step = _fused_step(maps)
    if compiled is None:
        compiled = not missing_kernels(sys)
    replayed_from, compile_s = None, 0.0
    if compiled:
        start = time.perf_counter()
        run = compiled_loop_of(sys, maps)
        compile_s = time.perf_counter() - start
        X, Y = run(T, x, step, progress)
        replayed_from = run.replayed_from
    else:
        X, Y = _drive(lambda k, t, xk: step(t, xk), T, x, sys.noutputs, progress)
    resp = ct.TimeResponseData(
        T, Y, X, np.zeros((0, N)), issiso=False, output_labels=sys.output_labels,
        input_labels=sys.input_labels, state_labels=sys.state_labels, sysname=sys.name,
        title="Fused response of " + sys.name, success=True)
    resp.compiled, resp.replayed_from, resp.compile_s = bool(compiled), replayed_from, compile_s
    return resp
