"""Every tracking controller by name: one :class:`~.descriptor.Controller` each.

The shipped ones are declared beside their laws: the seed paper's two (:mod:`.anitsmc`) and the
standard baselines they are compared with (:mod:`.pid`, :mod:`.computed_torque`,
:mod:`.backstepping`, :mod:`.smc`, :mod:`.super_twisting`). A user's own controller joins them
without an edit to auvtrack, in any of three ways:

- an **entry point** of the group ``auvtrack.controllers`` in the user's package
  (``[project.entry-points."auvtrack.controllers"] mine = "my_package.control:MINE"``),
  found by :func:`get_controller` in every process that has the package installed;
- a **spec** ``package.module:attribute`` wherever a controller's name is asked
  (``auvtrack benchmark --controller my_package.control:MINE``), imported when first looked up;
  the spec is the controller's name in results;
- :func:`register_controller` in a script, for this process (and the workers it forks).

What the entry point or the spec names is a :class:`~.descriptor.Controller` (tunable, with a
gain space), or a plain factory ``f(vehicle_nominal, gains=None, dt=0, name="controller")``,
which flies its own default gains and has no space to tune.

The learned policies shipped with the environments (``LEARNED``, ``auvtrack.envs.learned``)
are known by name too, but not listed by :func:`controller_names`: each flies only the vehicle it
was trained on, so the drivers that fly every listed controller leave them out unless asked
(the benchmark's default set flies each on its own task only). They need the ``envs`` extra
(Gymnasium).
"""

import importlib
import re
from collections.abc import Mapping
from importlib import metadata

from .anitsmc import ANITSMC, APISM
from .backstepping import BACKSTEPPING
from .computed_torque import COMPUTED_TORQUE
from .descriptor import Controller
from .pid import PID
from .smc import SMC
from .super_twisting import SUPER_TWISTING

__all__ = ["CONTROLLERS", "ENTRY_POINT_GROUP", "SHIPPED", "LEARNED", "get_controller", "controller_names",
           "register_controller", "parse_controller_spec", "PAPER_CONTROLLERS", "BASELINE_CONTROLLERS"]

#: The entry-point group a package registers its controllers in.
ENTRY_POINT_GROUP = "auvtrack.controllers"
#: The shipped controllers, by name, in the order the benchmark lists them.
SHIPPED = {c.name: c for c in (ANITSMC, APISM, PID, COMPUTED_TORQUE, BACKSTEPPING, SMC, SUPER_TWISTING)}
#: The learned policies, by name: ``package.module:attribute`` of each, imported when first looked up.
LEARNED = {"learned_station_bluerov2": "auvtrack.envs.learned:STATION_BLUEROV2"}
_REGISTERED = {}                # register_controller's
_LOOKED_UP = {}                 # the specs and entry points imported, each once per process
_SPEC = re.compile(r"^[A-Za-z_][\w]*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


def _entry_points():
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _as_controller(obj, name, where):
    """``obj`` (a descriptor or a factory) as a :class:`Controller` named ``name``."""
    if isinstance(obj, Controller):
        return obj if obj.name == name else obj.renamed(name)
    if callable(obj):
        return Controller(name, obj, summary=f"a factory of {where}, with its own default gains")
    raise ValueError(f"controller {name!r}: {where} is a {type(obj).__name__}, neither an auvtrack Controller nor a "
                     f"factory f(vehicle_nominal, gains=None, dt=0, name='controller')")


def parse_controller_spec(spec):
    """The controller a ``package.module:attribute`` spec names, imported.

    Parameters
    ----------
    spec : str
        ``package.module:attribute`` (the attribute may be dotted: ``module:Class.factory``).

    Returns
    -------
    Controller
        Named ``spec``.

    Raises
    ------
    ValueError
        Saying what is wrong: not of the form, a module that does not import (and why), an
        attribute it does not have, or an object that is no controller.
    """
    if not isinstance(spec, str) or not _SPEC.match(spec):
        raise ValueError(f"controller spec {spec!r}: expected package.module:factory (a module path, a colon, "
                         f"the name of a Controller or factory in it)")
    module_name, attribute = spec.split(":")
    try:
        obj = importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001 - a user's module that fails on import, whatever it raises
        raise ValueError(f"controller spec {spec!r}: cannot import {module_name!r} ({exc}); install the package "
                         f"or put its folder on PYTHONPATH") from None
    for part in attribute.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"controller spec {spec!r}: {module_name} has no {attribute!r}") from None
        obj = getattr(obj, part)
    return _as_controller(obj, spec, spec)


def get_controller(name):
    """The controller of this name: shipped, registered, an entry point's, or a ``module:factory`` spec.

    Parameters
    ----------
    name : str or Controller
        A name of :func:`controller_names`, or ``package.module:factory``; a
        :class:`Controller` is returned as it is.

    Returns
    -------
    Controller

    Raises
    ------
    ValueError
        For an unknown name (listing the known ones) or a bad spec.
    """
    if isinstance(name, Controller):
        return name
    if not isinstance(name, str):
        raise ValueError(f"controller: a name or package.module:factory (got {name!r})")
    if name in SHIPPED:
        return SHIPPED[name]
    if name in _REGISTERED:
        return _REGISTERED[name]
    if name in _LOOKED_UP:
        return _LOOKED_UP[name]
    if name in LEARNED:
        found = _learned(name)
    elif ":" in name:
        found = parse_controller_spec(name)
    else:
        ep = _entry_points().get(name)
        if ep is None:
            raise ValueError(f"unknown controller {name!r}; choose one of {controller_names()}, a learned policy "
                             f"({', '.join(LEARNED)}), or give your own as package.module:factory (or an entry "
                             f"point of the group {ENTRY_POINT_GROUP!r})")
        try:
            obj = ep.load()
        except Exception as exc:
            raise ValueError(f"controller {name!r}: its entry point {ep.value!r} does not load: {exc}") from None
        found = _as_controller(obj, name, f"entry point {ep.value!r}")
    _LOOKED_UP[name] = found
    return found


def _learned(name):
    """The learned policy ``name`` of :data:`LEARNED`, imported (a clear error without Gymnasium)."""
    module_name = LEARNED[name].split(":")[0]
    try:
        importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name not in ("gymnasium", "numba"):
            raise                         # a fault of auvtrack itself, not a missing extra
        raise ValueError(f"controller {name!r}: a learned policy of auvtrack.envs, which needs the envs extra "
                         f"({exc}); pip install \"auvtrack[envs]\"") from None
    return parse_controller_spec(LEARNED[name]).renamed(name)


def register_controller(controller, replace=False):
    """Add a controller to this process's registry (and the workers it forks).

    Parameters
    ----------
    controller : Controller
    replace : bool, optional
        Replace a registered one of the same name (never a shipped one).

    Returns
    -------
    Controller
    """
    if not isinstance(controller, Controller):
        raise ValueError(f"register_controller: an auvtrack Controller (got {type(controller).__name__})")
    name = controller.name
    if name in SHIPPED or name in LEARNED:
        raise ValueError(f"register_controller: {name!r} is a shipped controller; give yours another name")
    if name in _REGISTERED and not replace and _REGISTERED[name] is not controller:
        raise ValueError(f"register_controller: {name!r} is registered already; pass replace=True to replace it")
    _REGISTERED[name] = controller
    return controller


def controller_names():
    """The names known without a spec: shipped, registered, and the installed entry points'."""
    return list(SHIPPED) + sorted((set(_REGISTERED) | set(_entry_points())) - set(SHIPPED))


class _Factories(Mapping):
    """``{name: factory}`` of the registry (shipped, registered, entry points), as a mapping."""

    def __getitem__(self, name):
        try:
            return get_controller(name).factory
        except ValueError:
            raise KeyError(name) from None

    def __iter__(self):
        return iter(controller_names())

    def __len__(self):
        return len(controller_names())

    def __repr__(self):
        return f"CONTROLLERS({controller_names()})"


#: Controllers by name: each a factory ``f(vehicle_nominal, gains=None, dt=0, name="controller")``
#: (:func:`get_controller` gives the whole descriptor).
CONTROLLERS = _Factories()
#: The seed paper's two, for scripts that fly them side by side (the library reads the registry).
PAPER_CONTROLLERS = {c.name: c.factory for c in (ANITSMC, APISM)}
#: The baselines, for scripts (the library reads the registry).
BASELINE_CONTROLLERS = {c.name: c.factory for c in (PID, COMPUTED_TORQUE, BACKSTEPPING, SMC, SUPER_TWISTING)}
