"""Every tracking controller by name, each a factory ``f(vehicle_nominal, gains=None, dt=0, name="controller")``
with inputs ``eta, nu, eta_d, eta_d_dot, eta_d_ddot`` and output ``tau_c``.

The seed paper's two (:mod:`.sliding_mode`) and the standard baselines they are compared with:
:mod:`.pid`, :mod:`.computed_torque`, :mod:`.backstepping`, :mod:`.boundary_layer_smc`,
:mod:`.super_twisting`. Each baseline's ``gains=None`` is its ``default_*_gains(vehicle_nominal)``.
"""

from .backstepping import backstepping
from .boundary_layer_smc import smc
from .computed_torque import computed_torque
from .pid import pid
from .sliding_mode import anitsmc, apism
from .super_twisting import super_twisting

__all__ = ["CONTROLLERS", "PAPER_CONTROLLERS", "BASELINE_CONTROLLERS"]

#: The seed paper's controllers (their gains are :class:`~auvtrack.blocks.control.gains.Gains`).
PAPER_CONTROLLERS = {"anitsmc": anitsmc, "apism": apism}
#: The baselines, each with gains of its own type.
BASELINE_CONTROLLERS = {"pid": pid, "computed_torque": computed_torque, "backstepping": backstepping, "smc": smc,
                        "super_twisting": super_twisting}
#: Controllers by name.
CONTROLLERS = {**PAPER_CONTROLLERS, **BASELINE_CONTROLLERS}
