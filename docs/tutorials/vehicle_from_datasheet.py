"""
Adding a vehicle from a data sheet
==================================

A vehicle file holds numbers that a data sheet, a CAD export or a URDF gives in other
conventions. This tutorial writes one from such a data sheet, step by step: the numbers below
are an *example* data sheet of a 32 kg inspection vehicle with seven thrusters, not a real
vehicle's. The sheet uses the conventions of URDF and ROS: body axes FLU (x forward, y left,
z up), hydrodynamic derivatives with Fossen's signs (``X_u < 0``), the products of inertia
``P_xy = sum m x y`` about the centre of gravity as CAD prints them, and each thruster by its
position and roll-pitch-yaw. auvtrack's vehicle file takes body FRD, positive magnitudes, the
inertia tensor's entries about the body origin, and rpy in FRD; ``docs/vehicle_files.md`` is the
reference of every field.
"""

# %%
# The data sheet, as printed (FLU, Fossen's signs)
# ------------------------------------------------
import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy.integrate import solve_ivp

import auvtrack
from auvtrack.plant import state_derivative

sheet = {
    "rho": 1000.0, "g": 9.81,                              # fresh water
    "mass": 32.0, "volume": 0.0322,                        # kg, m^3
    "cog": [0.01, 0.0, -0.03], "cob": [0.0, 0.0, 0.02],    # m, FLU, from the body origin
    "I_cog": [0.85, 1.40, 1.55],                           # Ixx, Iyy, Izz about the CoG (kg m^2)
    "P_cog": [0.02, -0.06, 0.005],                         # products Pxy, Pxz, Pyz about the CoG (kg m^2)
    "added_mass": [-12.0, -26.0, -30.0, -0.4, -0.7, -0.5],  # X_udot .. N_rdot
    "Y_rdot": -1.2,                                        # = N_vdot, the sway-yaw coupling
    "linear": [-25.0, -40.0, -55.0, -3.0, -4.0, -3.0],     # X_u .. N_r
    "quadratic": [-60.0, -110.0, -130.0, -2.0, -3.0, -2.0],  # X_|u|u .. N_|r|r
    "thrust": (-40.0, 50.0),                               # N, reverse and forward
    # name, position (m, FLU), rpy (deg, FLU): the thruster pushes along its x axis
    "thrusters": [
        ("front-left", [0.22, 0.16, -0.02], [0, 0, -45]),
        ("front-right", [0.22, -0.16, -0.02], [0, 0, 45]),
        ("rear-left", [-0.22, 0.16, -0.02], [0, 0, 45]),
        ("rear-right", [-0.22, -0.16, -0.02], [0, 0, -45]),
        ("vertical front-left", [0.25, 0.18, 0.05], [0, -90, 0]),
        ("vertical front-right", [0.25, -0.18, 0.05], [0, -90, 0]),
        ("vertical rear", [-0.30, 0.0, 0.05], [0, -90, 0]),
    ],
}

# %%
# The conversions
# ---------------
# FLU to FRD: a vector ``v`` becomes ``P v`` with ``P = diag(1, -1, -1)``, a tensor ``P I P``, a
# 6x6 matrix ``T A T`` with ``T = diag(1, -1, -1, 1, -1, -1)``, and an rpy ``(r, p, y)``
# becomes ``(r, -p, -y)``. The inertia tensor's off-diagonal entries are minus the products of
# inertia, and the file wants it about the body origin: the parallel-axis theorem
# ``I_o = I_g - m S(r_G)^2`` moves it there (``S`` the cross-product matrix).
P = np.diag([1.0, -1.0, -1.0])
T = np.diag([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


def S(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


(Ixx, Iyy, Izz), (Pxy, Pxz, Pyz) = sheet["I_cog"], sheet["P_cog"]
I_g_flu = np.array([[Ixx, -Pxy, -Pxz], [-Pxy, Iyy, -Pyz], [-Pxz, -Pyz, Izz]])    # tensor entries
r_G = P @ sheet["cog"]
I_o = P @ I_g_flu @ P - sheet["mass"] * S(r_G) @ S(r_G)

A_flu = -np.diag(sheet["added_mass"])                    # magnitudes: Fossen's derivatives negated
A_flu[1, 5] = A_flu[5, 1] = -sheet["Y_rdot"]
A = T @ A_flu @ T                                        # v-r coupling: T keeps it (both flip)
D_lin, D_quad = -np.array(sheet["linear"]), -np.array(sheet["quadratic"])   # diagonal: T changes nothing

# %%
# Writing the file
# ----------------
# Every number is ``{ value, unit, source }``; the source says where the number came from and
# what was done to it. (TOML arrays and strings can be written as JSON.)


def q(value, unit, source):
    value = np.asarray(value, dtype=float).tolist()
    return f"{{ value = {json.dumps(value)}, unit = {json.dumps(unit)}, source = {json.dumps(source)} }}"


def vehicle_text(D_lin):
    lines = [
        'name = "inspector"', 'title = "Example inspection vehicle (tutorial data sheet)"', "",
        "[environment]",
        f"rho = {q(sheet['rho'], 'kg/m^3', 'example data sheet: fresh water')}",
        f"g = {q(sheet['g'], 'm/s^2', 'standard: gravity')}", "",
        "[rigid_body]",
        f"mass = {q(sheet['mass'], 'kg', 'example data sheet')}",
        f"volume = {q(sheet['volume'], 'm^3', 'example data sheet; buoyancy = rho g V')}",
        f"r_G = {q(r_G, 'm', 'example data sheet: CoG (FLU) -> FRD (x, -y, -z)')}",
        f"r_B = {q(P @ sheet['cob'], 'm', 'example data sheet: CoB (FLU) -> FRD (x, -y, -z)')}",
        "inertia = " + q(I_o, "kg m^2", "example data sheet: about the CoG, products of inertia negated to tensor "
                                        "entries, P I P to FRD, moved to the body origin with I_o = I_g - m S(r_G)^2"),
        "",
        "[hydrodynamics]",
        "added_mass = " + q(A, "kg, kg m, kg m^2",
                            "example data sheet: derivatives negated to magnitudes, T A T to FRD"),
        f"linear_damping = {q(D_lin, 'N s/m, N m s', 'example data sheet: derivatives negated to magnitudes')}",
        f"quadratic_damping = {q(D_quad, 'kg/m, N m s^2', 'example data sheet: derivatives negated to magnitudes')}",
    ]
    lo, hi = sheet["thrust"]
    for name, pos, rpy in sheet["thrusters"]:
        r, p, y = rpy
        lines += ["", "[[thrusters]]", f"name = {json.dumps(name)}",
                  f"position = {q(P @ pos, 'm', 'example data sheet: FLU -> FRD (x, -y, -z)')}",
                  "rpy = " + q([r, -p, -y], "deg",
                               f"example data sheet: rpy ({r}, {p}, {y}) deg FLU -> FRD (r, -p, -y)"),
                  f"u_min = {q(lo, 'N', 'example data sheet: full reverse')}",
                  f"u_max = {q(hi, 'N', 'example data sheet: full forward')}"]
    return "\n".join(lines) + "\n"


workdir = Path(tempfile.mkdtemp(prefix="auvtrack-tutorial-"))
path = workdir / "inspector.toml"
path.write_text(vehicle_text(D_lin))
print(path.read_text()[:900], "...")

# %%
# Loading it, and what the loader refuses
# ---------------------------------------
# A file with the sheet's signs left in is refused, naming the field:
bad = workdir / "inspector_signs.toml"
bad.write_text(vehicle_text(np.array(sheet["linear"])))
try:
    auvtrack.load_vehicle(bad)
except ValueError as exc:
    print("refused:", exc)

vehicle = auvtrack.load_vehicle(path)
print(vehicle)
print(f"weight {vehicle.weight:.1f} N, buoyancy {vehicle.buoyancy:.1f} N")

# %%
# Checking the thrusters against the sheet
# ----------------------------------------
# The thruster matrix in FLU, from the sheet's poses by rotation matrices, mapped to FRD by ``T``,
# must be the loader's ``B``.


def rotation(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return (np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
            @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))


B_flu = np.array([np.r_[e, np.cross(pos, e)] for _, pos, rpy in sheet["thrusters"]
                  for e in [rotation(*np.radians(rpy))[:, 0]]]).T
print("largest difference from the sheet's thruster matrix:", np.abs(T @ B_flu - vehicle.B).max())
print(np.array2string(np.asarray(vehicle.B), precision=3, suppress_small=True))

# %%
# A first run: coasting
# ---------------------
# No thrust, starting at 0.5 m/s forward and 0.3 rad/s yaw: the damping slows it, the sway-yaw
# added-mass coupling makes it sway, and 2 N of net buoyancy lifts it.
x0 = np.r_[0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.3]
sol = solve_ivp(lambda t, x: state_derivative(vehicle.model, x, np.zeros(6), np.zeros(6)), (0.0, 20.0), x0,
                max_step=0.05, rtol=1e-8, atol=1e-10)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
for k, label in ((6, "u (m/s)"), (7, "v (m/s)"), (11, "r (rad/s)")):
    ax1.plot(sol.t, sol.y[k], label=label)
ax1.set_xlabel("time (s)")
ax1.legend()
ax1.grid(True, alpha=0.3)
ax2.plot(sol.t, sol.y[2])
ax2.invert_yaxis()
ax2.set_xlabel("time (s)")
ax2.set_ylabel("depth (m)")
ax2.grid(True, alpha=0.3)
fig.suptitle("inspector, coasting with no thrust")
fig.tight_layout()
plt.show()
