"""The compiled kernels of MPPI's built-in sampler and selector, for the components that
use them (``mppi_sampler``, ``mppi``): components reach :mod:`navkit.kernels` only through
:mod:`navkit.plugin`."""

from __future__ import annotations

from types import ModuleType

from navkit import kernels


def compiled_mppi() -> ModuleType | None:
    """:mod:`navkit.kernels.mppi` when the compiled kernel is selected
    (:func:`navkit.kernels.selected_kernel` is ``"numba"``: ``NAVKIT_KERNEL``,
    ``navkit.kernels.use_kernel``, by default where ``navkit[fast]`` is installed), else
    None, for the numpy path. The module, and so numba, is imported on the first call that
    selects it, not before."""
    if kernels.selected_kernel() != "numba":
        return None
    from navkit.kernels import mppi  # noqa: PLC0415 (optional: navkit[fast], numba)

    return mppi
