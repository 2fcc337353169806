"""Full transient model of the pilot stage and main spool (Section 3 of Tamburrano et al.,
Energies 2020, 13, 2267): eqs (1)-(26), a compiled stiff integrator, test benches and metrics.

Public API: :func:`system_from_study`, :func:`simulate`, :class:`StepTest`, :class:`SineTest`,
:class:`DemandTest`, :func:`threshold`, the parameter sections :class:`Pilot`, :class:`Amplifier`,
:class:`Controller`, :class:`Solver`.
"""

import importlib

from explorer.physics.transient.model_params import Amplifier, Controller, Pilot, Solver

#: public name -> submodule, imported on first use: the integrator and the right-hand side are
#: compiled with numba, which the study parser (it reads the parameter sections above) and the
#: numpy-only commands (``explorer evaluate``) must not pay for
_LAZY = {
    "DemandTest": "benches",
    "SineTest": "benches",
    "StepTest": "benches",
    "TransientResult": "system",
    "TransientSystem": "system",
    "simulate": "system",
    "system_from_study": "system",
    "threshold": "resolution",
}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f"explorer.physics.transient.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'explorer.physics.transient' has no attribute {name!r}")


__all__ = [
    "Pilot",
    "Amplifier",
    "Controller",
    "Solver",
    "StepTest",
    "SineTest",
    "DemandTest",
    "TransientSystem",
    "TransientResult",
    "system_from_study",
    "simulate",
    "threshold",
]
