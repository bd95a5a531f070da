"""Navigation: the aiding sensors (:mod:`.sensors`), the IMU and its error model (:mod:`.imu`), the
model-based estimators (:mod:`.estimators`, the EKF's kernel :mod:`.ekf_kernel`), the DVL-aided
inertial filter (:mod:`.ins`, its strapdown mechanisation :mod:`.strapdown`, its aiding
measurement models :mod:`.aiding` and its kernel :mod:`.ins_kernel`), and the Kalman algebra both
filters' kernels share (:mod:`.kalman`). Imports nothing of :mod:`auvtrack.blocks.control`.

The public names are gathered in :mod:`auvtrack.blocks`.
"""
