"""Every tracking controller by name, each a factory ``f(vehicle_nominal, gains=None, dt=0, name="controller")``
with inputs ``eta, nu, eta_d, eta_d_dot, eta_d_ddot`` and output ``tau_c``.

The seed paper's two (:mod:`.sliding_mode`) and the standard baselines they are compared with:
:mod:`.pid`, :mod:`.computed_torque`, :mod:`.backstepping`, :mod:`.boundary_layer_smc`,
:mod:`.super_twisting`. Each baseline declares its tunable gain space and the map from a point
of it to its gains (:mod:`.gain_space`); its ``gains=None`` is the vehicle's default point.
"""

from .backstepping import BACKSTEPPING_GAIN_SPACE, backstepping, backstepping_gains_at
from .boundary_layer_smc import SMC_GAIN_SPACE, smc, smc_gains_at
from .computed_torque import COMPUTED_TORQUE_GAIN_SPACE, computed_torque, computed_torque_gains_at
from .pid import PID_GAIN_SPACE, pid, pid_gains_at
from .sliding_mode import anitsmc, apism
from .super_twisting import SUPER_TWISTING_GAIN_SPACE, super_twisting, super_twisting_gains_at

__all__ = ["CONTROLLERS", "PAPER_CONTROLLERS", "BASELINE_CONTROLLERS", "BASELINE_GAIN_SPACES", "BASELINE_GAINS_AT"]

#: The seed paper's controllers (their gains are :class:`~auvtrack.blocks.control.gains.Gains`).
PAPER_CONTROLLERS = {"anitsmc": anitsmc, "apism": apism}
#: The baselines, each with gains of its own type.
BASELINE_CONTROLLERS = {"pid": pid, "computed_torque": computed_torque, "backstepping": backstepping, "smc": smc,
                        "super_twisting": super_twisting}
#: Controllers by name.
CONTROLLERS = {**PAPER_CONTROLLERS, **BASELINE_CONTROLLERS}
#: Each baseline's tunable gain space (a tuple of ``GainParameter``).
BASELINE_GAIN_SPACES = {"pid": PID_GAIN_SPACE, "computed_torque": COMPUTED_TORQUE_GAIN_SPACE,
                        "backstepping": BACKSTEPPING_GAIN_SPACE, "smc": SMC_GAIN_SPACE,
                        "super_twisting": SUPER_TWISTING_GAIN_SPACE}
#: Each baseline's gains at a point of its space: ``f(vehicle_nominal, point)``.
BASELINE_GAINS_AT = {"pid": pid_gains_at, "computed_torque": computed_torque_gains_at,
                     "backstepping": backstepping_gains_at, "smc": smc_gains_at,
                     "super_twisting": super_twisting_gains_at}
