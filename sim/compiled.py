"""The compiled loop: one numba function composed from the blocks' own kernels.

Every sampled auvtrack block carries a :class:`~auvtrack.core.BlockKernel`: the compiled
functions its ``outfcn`` and ``updfcn`` call. :func:`compiled_loop` writes, for one diagram,
the loop that ``simulate(method="fused")`` runs in Python (the :class:`~auvtrack.sim.plan.Plan`:
blocks in dependency order, each block's inputs gathered by index from one flat signal vector
of block outputs and external inputs, then the updates) as the source of a single function
calling those kernels, and compiles it with numba. Nothing of the model or the law is written
twice: the generated code is only the wiring.

The generated function is compiled once per diagram shape (the same kernels and index maps;
parameter values are arguments, so another vehicle or other gains reuse it) and cached on disk
(``~/.cache/auvtrack/loops``, or ``$AUVTRACK_CACHE_DIR``), so later processes load it.
"""

import hashlib
import importlib.util
import inspect
import os
from pathlib import Path
from sys import modules as _loaded_modules

import numpy as np

from ..core.jit import JIT_ENABLED, _unowned, inlining_into_loops, package_digest
from .plan import MethodError

__all__ = ["compiled_loop", "missing_kernels"]

_CACHE = {}


def missing_kernels(sys):
    """Why ``sys`` cannot run compiled: a list of reasons, empty when it can.

    Parameters
    ----------
    sys : control.InterconnectedSystem or control.NonlinearIOSystem

    Returns
    -------
    list of str
    """
    if not JIT_ENABLED:
        return ["numba is not installed or NUMBA_DISABLE_JIT is set (pip install 'auvtrack[fast]')"]
    why = []
    for b in getattr(sys, "syslist", [sys]):
        kernel = getattr(b, "kernel", None)
        if kernel is None:
            why.append(f"block '{b.name}' has no compiled kernel")
            continue
        for fn in (kernel.output, kernel.update, kernel.output_update):
            if fn is not None and _importable(fn) is None:
                why.append(f"block '{b.name}' has a kernel that is a closure or lives in __main__ "
                           f"({getattr(fn, '__qualname__', fn)}): numba cannot cache its loop, and compiling it "
                           "afresh would take tens of seconds every run; define it at module level in an "
                           "importable module")
                break
        else:
            if _defined_in_main(kernel.params):
                why.append(f"block '{b.name}' has kernel params of a class defined in __main__ "
                           f"({type(kernel.params).__qualname__}): numba's cache cannot key the loop on it, so "
                           "every run would compile the loop again; define the class in an importable module")
    return why


def _defined_in_main(params):
    """Whether ``params`` (a named tuple, or a tuple of them) has a class of ``__main__`` in it."""
    if not isinstance(params, tuple):
        return False
    return type(params).__module__ == "__main__" or any(_defined_in_main(v) for v in params)


def _contiguous(index):
    """``(start, stop)`` when ``index`` is ``start, start + 1, ..., stop - 1``, else None."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return int(index[0]), int(index[0] + index.size)
    return None


def _generate(plan, y_index):
    """Source of ``run_steps`` and the globals it needs.

    Every buffer is allocated once, before the loop: a small array costs a heap allocation,
    more than most kernels' arithmetic. A block input gathered from consecutive signals is a
    slice of the signal vector (a view); any other is copied into a buffer of its own. The
    states and outputs of step ``k`` are written to row ``k`` of ``X`` and ``Y`` (shape
    ``(N, n)``): one contiguous row a step, where a column of an ``(n, N)`` array would touch a
    cache line (and a page) per value.

    Inside the loop its arrays (its buffers, the arguments, its blocks' parameters) are used
    unowned (``auvtrack.core.jit._unowned``), free of numba's atomic reference counts at every
    view and tuple of them: the call holds them throughout. The buffers are views of ``own``,
    which every return reads, so that ``own`` lives until the call ends.
    """
    blocks = plan.blocks
    n_sig = plan.n_out + plan.n_ext
    g = {"np": np, "N_OUT": plan.n_out, "N_EXT": plan.n_ext, "N_SIG": n_sig, "NX": plan.nstates,
         "Y_INDEX": y_index, "UNOWNED": _unowned}
    gathers, inputs, buffers = [], {}, [("sig", n_sig), ("x", plan.nstates), ("x_next", plan.nstates)]
    for i in plan.order:
        src = plan.sources[i]
        span = _contiguous(src)
        if span is not None:
            inputs[i] = f"sig[{span[0]}:{span[1]}]"
        elif src.size:
            g[f"S{i}"] = src
            buffers.append((f"u{i}", int(src.size)))
            gathers.append(i)
            inputs[i] = f"u{i}"
        else:
            inputs[i] = "sig[0:0]"
    lines = ["def run_steps(T, k0, k1, x_start, X, Y, P, done, U):",
             f"    own = np.zeros({sum(n for _, n in buffers)})    # every buffer of the loop, held by this call",
             "    work = UNOWNED(own)",
             "    T, X, Y, done, U = UNOWNED(T), UNOWNED(X), UNOWNED(Y), UNOWNED(done), UNOWNED(U)"]
    start, spans = 0, {}
    for name, n in buffers:
        lines.append(f"    {name} = work[{start}:{start + n}]")
        spans[name] = (start, start + n)
        start += n
    x_own = "own[{}:{}]".format(*spans["x"])    # the state, read from own: the returns keep own alive
    lines.append("    x[:] = x_start")
    params_at = len(lines)               # the parameters, unowned, go here (below, once they are known)
    lines += ["    for k in range(k0, k1):",
              "        done[0] = k",
              "        t = T[k]",
              "        X[k, :] = x",
              "        for j in range(N_EXT):",
              "            sig[N_OUT + j] = U[j, k]"]

    def gather(i):                    # copy block i's inputs from the signal vector into u{i}
        return [f"        for j in range({plan.sources[i].size}):", f"            u{i}[j] = sig[S{i}[j]]"]

    params, updated = [], set()
    p_index, p_names = {}, []
    for i in plan.order:
        b, kern = blocks[i], blocks[i].kernel
        xs, ys = plan.xs[i], plan.ys[i]
        lines.append(f"        # {b.name}")
        if i in gathers and plan.feedthrough[i]:
            lines += gather(i)
        if kern.params is None:                       # a source: output(t)
            g[f"F{i}"] = kern.output
            lines.append(f"        sig[{ys.start}:{ys.stop}] = F{i}(t)")
            continue
        p_index[i] = len(params)
        params.append(kern.params)
        p_names.append(b.name)
        call_args = f"t, x[{xs.start}:{xs.stop}], {inputs[i]}, P{p_index[i]}"
        if kern.output_update is not None and b.nstates and plan.feedthrough[i]:
            g[f"B{i}"] = kern.output_update
            lines.append(f"        y, xn = B{i}({call_args})")
            lines.append(f"        sig[{ys.start}:{ys.stop}] = y")
            lines.append(f"        x_next[{xs.start}:{xs.stop}] = xn")
            updated.add(i)
        else:
            g[f"F{i}"] = kern.output
            lines.append(f"        sig[{ys.start}:{ys.stop}] = F{i}({call_args})")
    for i in plan.stateful:
        if i in updated:
            continue
        kern, xs = blocks[i].kernel, plan.xs[i]
        g[f"U{i}"] = kern.update
        if i in gathers and not plan.feedthrough[i]:   # its inputs as they are after every output
            lines += gather(i)
        lines.append(f"        x_next[{xs.start}:{xs.stop}] = U{i}(t, x[{xs.start}:{xs.stop}], {inputs[i]}, "
                     f"P{p_index[i]})")
    lines += ["        for j in range(Y_INDEX.size):",
              "            Y[k, j] = sig[Y_INDEX[j]]",
              "        for v in x_next:",
              "            if not np.isfinite(v):",        # stop: Python replays the step and reports
              f"                return k, {x_own}.copy()",
              "        x[:] = x_next",
              "    done[0] = k1",
              f"    return k1, {x_own}.copy()"]
    classes = {}                         # the parameters' named-tuple classes, by the names the source gives them
    lines[params_at:params_at] = [f"    P{j} = {_unowned_expr(value, f'P[{j}]', classes)}"
                                  for j, value in enumerate(params)]
    g.update({name: cls for cls, name in classes.items()})
    return "\n".join(lines) + "\n", g, tuple(params), tuple(p_names)


def _layout(value):
    """Where a block's kernel parameters hold arrays: the loop rebuilds them by this layout
    (:func:`_unowned_expr`), so another block's must have the same to run in it.
    """
    if isinstance(value, np.ndarray):
        return "array"
    if isinstance(value, tuple):
        return (type(value), tuple(_layout(v) for v in value))
    return None


def _unowned_expr(value, expr, classes):
    """The source of ``value`` (``expr``: a block's kernel parameters) with every array in it
    unowned (``auvtrack.core.jit._unowned``): named tuples rebuilt by their classes (named in
    ``classes``, a dict class -> name), tuples by their items, other values as they are.
    """
    if isinstance(value, np.ndarray):
        return f"UNOWNED({expr})"
    if isinstance(value, tuple) and hasattr(type(value), "_fields"):
        if not _importable_class(type(value)):  # a class the loop's module cannot import: as it is
            return expr
        name = classes.setdefault(type(value), f"K{len(classes)}")
        fields = ", ".join(_unowned_expr(getattr(value, f), f"{expr}.{f}", classes) for f in value._fields)
        return f"{name}({fields})"
    if isinstance(value, tuple):
        return "(" + "".join(_unowned_expr(v, f"{expr}[{k}]", classes) + ", " for k, v in enumerate(value)) + ")"
    return expr


def _importable_class(cls):
    """Whether ``from cls.__module__ import cls.__qualname__`` gives ``cls`` (a named tuple made
    by ``namedtuple("Name", ...)`` under another name, or inside a function, does not).
    """
    where = _importable(cls)
    if where is None:
        return False
    try:
        return getattr(importlib.import_module(where[0]), where[1], None) is cls
    except ImportError:
        return False


def _importable(fn):
    """``(module, name)`` by which a kernel can be imported, or None (a closure, ``__main__``)."""
    py = getattr(fn, "py_func", fn)
    mod, name = getattr(py, "__module__", None), getattr(py, "__qualname__", "")
    if not mod or mod == "__main__" or "<" in name or "." in name:
        return None
    return mod, name


def _sources_outside_the_package(funcs):
    """The source text of the files of the kernels that are not auvtrack's (a user's module): a
    loop inlines them, so its cached file must change when they do.
    """
    files = set()
    for fn in funcs:
        py = getattr(fn, "py_func", fn)
        if (getattr(py, "__module__", "") or "").split(".")[0] != "auvtrack":
            try:
                files.add(inspect.getsourcefile(py))
            except TypeError:
                continue
    return "".join(Path(f).read_text() for f in sorted(f for f in files if f and Path(f).is_file()))


def _compile(source, g, name):
    """Compile ``run_steps`` from a module file on disk (every kernel can be imported:
    :func:`missing_kernels` refuses closures and ``__main__`` functions first).

    numba caches compiled code only for functions defined in files; the generated loop is
    written once to ``loop_<hash>.py`` in :func:`_cache_dir` (the hash covers the source, the
    kernels' sources, the files of a user's kernels and numba's version), so later processes
    load it instead of compiling it again. Without a writable cache folder the loop is compiled in
    memory, once a process.
    """
    import numba

    funcs = {k: v for k, v in g.items() if callable(v) and k != "np"}
    where = {k: _importable(v) for k, v in funcs.items()}
    if all(where.values()):
        header = ["import numpy as np", "from numpy import array, int64", "import numba"]
        header += [f"from {mod} import {attr} as {k}" for k, (mod, attr) in sorted(where.items())]
        for k, v in sorted(g.items()):
            if isinstance(v, np.ndarray):
                header.append(f"{k} = array({v.tolist()!r}, dtype={v.dtype.name})")
            elif isinstance(v, (int, np.integer)):
                header.append(f"{k} = {int(v)}")
        text = "\n".join(header) + "\n\n\n" + source.replace(
            "def run_steps", "@numba.njit(cache=True, error_model='numpy')\ndef run_steps", 1)
        digest = hashlib.sha256((text + package_digest() + _sources_outside_the_package(funcs.values())).encode()
                                ).hexdigest()[:20]
        try:
            folder = _cache_dir()
            path = folder / f"loop_{digest}.py"
            if not path.exists():
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(text)
                os.replace(tmp, path)             # atomic: parallel workers may race here
            spec = importlib.util.spec_from_file_location(f"auvtrack_loop_{digest}", path)
            module = importlib.util.module_from_spec(spec)
            _loaded_modules[spec.name] = module       # numba's cache finds the function by its module
            spec.loader.exec_module(module)
            return module.run_steps
        except OSError:
            pass                                  # no writable cache: compile in memory below
    namespace = dict(g)
    exec(compile(source, f"<auvtrack compiled loop of {name}>", "exec"), namespace)  # noqa: S102
    return numba.njit(error_model="numpy")(namespace["run_steps"])


def _cache_dir():
    """``$AUVTRACK_CACHE_DIR``, else ``$XDG_CACHE_HOME/auvtrack/loops`` (``~/.cache`` by default)."""
    explicit = os.environ.get("AUVTRACK_CACHE_DIR")
    if explicit:
        folder = Path(explicit)
    else:
        folder = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "auvtrack" / "loops"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _output_map(plan):
    """Where the compiled loop reads each system output in ``sig``, and how to finish them:
    ``(y_index, finish)``; ``finish`` is None when the outputs are read directly, else a
    function of the logged signal vectors (outputs with gains or sums, as python-control).
    """
    if plan.y_index is not None:
        in_sources = [plan.sources[i] for i in range(len(plan.blocks))]
        if not plan.reads_inputs:
            return plan.y_index, None
        if all(src is not None for src in in_sources):     # an output that reads a block input
            flat = np.concatenate(in_sources) if in_sources else np.zeros(0, dtype=np.intp)
            y = plan.y_index.copy()
            from_inputs = y >= plan.n_out
            y[from_inputs] = flat[y[from_inputs] - plan.n_out]
            return y, None
    n_sig = plan.n_out + plan.n_ext

    def finish(S):
        # python-control's output_map @ [block outputs, block inputs], step by step
        Y = np.empty((plan.om.shape[0], S.shape[1]))
        for k in range(S.shape[1]):
            sig = S[:, k]
            ylist = np.concatenate([sig[:plan.n_out]] + [plan._input(i, sig, sig[:plan.n_out], sig[plan.n_out:])
                                                         for i in range(len(plan.blocks))])
            Y[:, k] = plan.om @ ylist
        return Y
    return np.arange(n_sig, dtype=np.intp), finish


def compiled_loop(sys, plan):
    """The compiled fixed-step loop of a sampled diagram whose blocks all have kernels.

    Parameters
    ----------
    sys : control.InterconnectedSystem or Block
        Sampled; every block input one signal with gain 1 (external inputs too).
    plan : Plan
        ``Plan(sys, direct=True)``: the Python loop of the same diagram, which reports an
        error or a non-finite state met by the compiled loop with the blocks' own messages.

    Returns
    -------
    run : callable
        ``run(T, x0, U, progress=None, params=None) -> (X, Y)``: states and outputs at every
        ``T[k]``, external inputs ``U[:, k]``. ``X`` and ``Y`` are the transposes of arrays of
        one row per step (Fortran-ordered views). ``run.replayed_from`` is the step from which a
        run went on in Python (an error or a non-finite state), else None.

        ``params`` (a dict ``{block name: kernel params}``) runs the same compiled loop with
        other constants for the blocks named: each value is the ``kernel.params`` of a block
        built like the diagram's (same kernel functions, other numbers), so a Monte Carlo
        campaign reruns one loop without building a diagram per run. The Python replay knows
        only the diagram's own blocks, so such a run is not replayed: it stops where the
        compiled loop stopped, ``run.stopped_at`` is that step (else None) and the states and
        outputs from there on are NaN. ``run.param_names`` lists the blocks with parameters.
        ``run`` raises ``ValueError`` for a block not in the diagram, or parameters laid out
        otherwise than its block's (another class, a number where it has an array).

    Raises
    ------
    MethodError
        If a block has no importable kernel or numba is missing (:func:`missing_kernels`), a
        block input is a weighted sum, or blocks form a group swept to a fixed point.
    """
    why = missing_kernels(sys)
    if why:
        raise MethodError("simulate(method='compiled'): " + "; ".join(why) + "; use method='fused'")
    for i, b in enumerate(plan.blocks):
        if plan.sources[i] is None:
            raise MethodError(f"compiled_loop: block '{b.name}' reads a weighted sum of signals (a gain or a sum "
                             "in the connections): the compiled loop gathers inputs by index; use "
                             "simulate(method='fused'), or put the gain in a block")
    for group, swept in zip(plan.groups, plan._swept, strict=True):
        if swept:
            raise MethodError(f"compiled_loop: blocks {plan.describe_group(group)} feed each other through "
                             "feedthrough; use simulate(method='fused')")
    y_index, finish = _output_map(plan)
    source, g, kernel_params, param_names = _generate(plan, y_index)
    key = (source, tuple((k, id(v)) for k, v in sorted(g.items()) if not isinstance(v, (int, np.ndarray))),
           tuple(v.tobytes() for k, v in sorted(g.items()) if isinstance(v, np.ndarray)))
    if key not in _CACHE:
        _CACHE[key] = _compile(source, g, sys.name)
    run_steps = _CACHE[key]
    n_y, nx, n_ext = y_index.size, plan.nstates, plan.n_ext
    layouts = tuple(_layout(p) for p in kernel_params)   # what other constants must match, once
    if not run_steps.signatures:
        # compile (or load from the cache) now, with a run of no steps, so that the time it
        # takes is not counted as the simulation's
        with inlining_into_loops():             # the whole models inlined into the loop
            run_steps(np.zeros(1), 0, 0, np.zeros(nx), np.empty((1, nx)), np.empty((1, n_y)), kernel_params,
                      np.zeros(1, dtype=np.int64), np.zeros((n_ext, 1)))

    def run(T, x0, U, progress=None, params=None):
        run.replayed_from = run.stopped_at = None
        P = kernel_params
        if params is not None:
            unknown = sorted(set(params) - set(param_names))
            if unknown:
                raise ValueError(f"compiled loop of '{sys.name}': no block {unknown} with parameters; "
                                 f"choose among {list(param_names)}")
            P = tuple(params.get(name, p) for name, p in zip(param_names, kernel_params, strict=True))
            for name, p, diagram_p, layout in zip(param_names, P, kernel_params, layouts, strict=True):
                if _layout(p) != layout:
                    raise ValueError(f"compiled loop of '{sys.name}': the parameters given for block '{name}' "
                                     f"({type(p).__name__}) are not laid out as its own ({type(diagram_p).__name__}): "
                                     "build the block as the diagram's (the same kind, other numbers)")
        N = T.size
        # step k's states and outputs are row k of XT and YT (the layout the loop writes fastest);
        # X and Y, shape (n, N), are their transposes: views, not copies
        XT, YT = np.empty((N, x0.size)), np.empty((N, n_y))
        X, Y = XT.T, YT.T
        U = np.ascontiguousarray(U, dtype=float).reshape(n_ext, N)
        done = np.zeros(1, dtype=np.int64)
        # without progress to report, the whole run is one call (each call checks its arguments)
        chunk = max(1, N // 100) if progress is not None else N
        k, x = 0, np.array(x0, dtype=float)
        while k < N:
            stop = min(N, k + chunk)
            X[:, k], done[0] = x, k                 # where a replay starts if the call fails at once
            try:
                with inlining_into_loops():          # were other constants' types to compile it again
                    k, x = run_steps(T, k, stop, x, XT, YT, P, done, U)
            except Exception:  # noqa: BLE001 - replayed in Python below, which raises the block's own error
                k = int(done[0])
                x = X[:, k].copy()
            if k < stop and params is not None:
                run.stopped_at = k                   # other constants: the Python blocks cannot replay it
                X[:, k + 1:] = np.nan
                Y[:, k:] = np.nan
                break
            if k < stop:
                # an error or a non-finite state at step k: from there on in Python, which
                # reports it (or carries on) exactly as the blocks do
                run.replayed_from = k
                for j in range(k, N):
                    X[:, j] = x
                    sig = plan.outputs(T[j], x, U[:, j])
                    Y[:, j] = sig[y_index]
                    x = plan.advance(T[j], x)
                    if progress is not None and ((j + 1) % chunk == 0 or j == N - 1):
                        progress(j + 1, N)
                break
            if progress is not None:
                progress(k, N)
        return X, (Y if finish is None else finish(Y))

    run.param_names = param_names
    run.replayed_from = run.stopped_at = None
    return run
