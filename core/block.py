"""The block protocol: what a block declares so that every driver can run it.

A block is a ``control.NonlinearIOSystem``; python-control's ``input_output_response``,
``interconnect``, ``linearize`` and ``copy`` take it as they take any other. :class:`Block`
adds, as declared read-only properties set once by the factory that builds it, what the fast
drivers of :mod:`auvtrack.sim` need and cannot find out safely by themselves:

``direct_feedthrough``
    Whether the output depends on the input at the same instant. Declared, never guessed:
    a probe at one point cannot see a dead zone, a time switch or ``y = x u`` at ``x = 0``.
``kernel``
    The block's functions in compilable form (:class:`BlockKernel`), or None.
``parameters``
    The frozen objects the block was built from (a vehicle, gains, a control law, a link),
    read-only. python-control's ``params`` is a flat dict that ``interconnect`` merges
    across blocks (two blocks with a key ``"vehicle"`` would silently share one), and whose
    values it passes to every call; auvtrack's parameters are validated, frozen dataclasses
    captured by the block's functions instead, and shown here.
``initial_state(vehicle_state, reference)``
    The block's state when the vehicle starts at ``vehicle_state`` and the reference at
    ``reference``; one signature for every block (:func:`initial_state_of`).

To write a block of your own: build it with :class:`Block` (or any python-control system, then
the drivers assume feedthrough unless it has no inputs), keep its output function pure, and put
whatever it remembers in its state (docs/architecture.md, "The block protocol").
"""

from copy import deepcopy
from types import MappingProxyType
from typing import NamedTuple

import control as ct
import numpy as np

__all__ = ["Block", "BlockKernel", "feedthrough_of", "initial_state_of"]


class BlockKernel(NamedTuple):
    """A sampled block's functions in compilable form, for the compiled loop (:mod:`auvtrack.sim`).

    The block's own ``outfcn`` and ``updfcn`` call these same functions (after checking their
    inputs), so a diagram composed from kernels computes what the diagram of blocks does. The
    filters are the exception: their Python path is filterpy's (the reference), and their
    kernels write its Kalman algebra out, checked against it step by step to 1e-9
    (``blocks/inertial_kernel.py``, ``blocks/estimation_kernel.py``).
    Each function takes ``(t, x, u, params)``, ``params`` the named tuple below.

    Attributes
    ----------
    output : callable
        ``output(t, x, u, params) -> y``; with ``params`` None, a source's ``output(t) -> y``.
    update : callable or None
        ``update(t, x, u, params) -> x_next``; None for a block without states.
    params : tuple or None
        The block's constants, a named tuple (numbers and arrays).
    output_update : callable or None
        ``output_update(t, x, u, params) -> (y, x_next)`` in one evaluation, for a block whose
        output and update share their work (the controller); None otherwise.
    """

    output: object
    update: object
    params: tuple
    output_update: object = None


class Block(ct.NonlinearIOSystem):
    """A python-control nonlinear block that declares what the drivers need.

    Parameters
    ----------
    updfcn, outfcn : callable or None
        As ``control.NonlinearIOSystem``: ``f(t, x, u, params)``.
    direct_feedthrough : bool
        Whether the output depends on the input at the same instant.
    kernel : BlockKernel, optional
        Compilable functions of a sampled block.
    parameters : dict, optional
        Frozen objects the block was built from, exposed read-only as :attr:`parameters`.
    initial_state : callable, optional
        ``initial_state(vehicle_state, reference) -> x0`` (see :meth:`initial_state`); None:
        zeros.
    **kwargs
        ``inputs``, ``outputs``, ``states``, ``dt``, ``name``, ... of ``NonlinearIOSystem``.
    """

    # the declared parts are immutable and shared by copies (python-control's ``copy`` is a
    # deepcopy: it would duplicate a vehicle, compiled dispatchers and, for a link, a socket)
    _SHARED = ("_direct_feedthrough", "_kernel", "_parameters", "_initial_state_fn", "updfcn", "outfcn")

    def __init__(self, updfcn, outfcn, *, direct_feedthrough, kernel=None, parameters=None, initial_state=None,
                 **kwargs):
        super().__init__(updfcn, outfcn, **kwargs)
        if not isinstance(direct_feedthrough, (bool, np.bool_)):
            raise ValueError(f"block '{self.name}': direct_feedthrough must be True or False "
                             f"(got {direct_feedthrough!r})")
        if kernel is not None and not isinstance(kernel, BlockKernel):
            raise ValueError(f"block '{self.name}': kernel must be a BlockKernel (got {type(kernel).__name__})")
        self._direct_feedthrough = bool(direct_feedthrough)
        self._kernel = kernel
        self._parameters = MappingProxyType(dict(parameters or {}))
        self._initial_state_fn = initial_state

    @property
    def direct_feedthrough(self):
        """bool: whether the output depends on the input at the same instant (declared)."""
        return self._direct_feedthrough

    @property
    def kernel(self):
        """BlockKernel or None: the compilable functions of a sampled block."""
        return self._kernel

    @property
    def parameters(self):
        """Mapping: the frozen objects the block was built from (read-only)."""
        return self._parameters

    def initial_state(self, vehicle_state=None, reference=None):
        """The block's initial state.

        Parameters
        ----------
        vehicle_state : array_like, shape (12,), optional
            ``[eta0, nu0]`` of the vehicle at the start (m, rad, m/s, rad/s).
        reference : tuple of ndarray, optional
            ``(eta_d, eta_d_dot, eta_d_ddot)`` at the start.

        Returns
        -------
        ndarray, shape (nstates,)
        """
        if self._initial_state_fn is None:
            return np.zeros(self.nstates)
        x0 = np.asarray(self._initial_state_fn(vehicle_state, reference), dtype=float).reshape(-1)
        if x0.shape != (self.nstates,):
            raise ValueError(f"block '{self.name}': initial_state gave {x0.size} values for {self.nstates} states")
        return x0

    # python-control calls a stateless block's functions with x = [] (a list); compiled
    # kernels need arrays
    def _out(self, t, x, u):
        return super()._out(t, np.asarray(x, dtype=float), u)

    def _rhs(self, t, x, u):
        return super()._rhs(t, np.asarray(x, dtype=float), u)

    def __deepcopy__(self, memo):
        new = object.__new__(type(self))
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            new.__dict__[key] = value if key in self._SHARED else deepcopy(value, memo)
        return new


def feedthrough_of(block):
    """Whether ``block``'s output may depend on its input at the same instant.

    A :class:`Block` says so itself. A linear system by its ``D`` matrix. Any other block
    without inputs has none; any other with inputs is assumed to have it (never guessed from
    a probe). The drivers evaluate blocks assumed to have feedthrough that feed each other
    as python-control does, by sweeping them until their outputs stop changing.

    Parameters
    ----------
    block : control.InputOutputSystem
        Any python-control system.

    Returns
    -------
    bool
    """
    if isinstance(block, Block):
        return block.direct_feedthrough
    if not block.ninputs:
        return False
    if isinstance(block, ct.StateSpace):
        return bool(np.any(block.D))
    return True


def initial_state_of(block, vehicle_state=None, reference=None):
    """``block.initial_state(vehicle_state, reference)`` for a :class:`Block`, zeros otherwise.

    Parameters
    ----------
    block : control.InputOutputSystem
        Any python-control system.
    vehicle_state : array_like, shape (12,), optional
        ``[eta0, nu0]`` (m, rad, m/s, rad/s).
    reference : tuple of array_like, optional
        ``(eta_d, eta_d_dot, eta_d_ddot)`` at the start.
    """
    if isinstance(block, Block):
        return block.initial_state(vehicle_state, reference)
    return np.zeros(block.nstates)
