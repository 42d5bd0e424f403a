"""Serial-arm kinematics for Cartesian trajectory scaling (seed ch. 3, §3.2 and §3.5).

- ``arm``: ``ArmKinematics``, pinocchio's model of record and the Python entry points;
- ``chain``: numba kernels for FK, J_T, J_T', J_T'' (eqs. 3.50-3.59) and a, b, c (eqs. 3.31-3.35);
- ``ik``: numba Newton and damped least-squares inverse kinematics, their status codes;
- ``linalg``: LU of a small matrix, rotation error log(Rd R^T), cross product.
"""
