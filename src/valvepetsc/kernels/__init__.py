"""Numba kernels: element residuals and Jacobians, one fixed calling convention."""
