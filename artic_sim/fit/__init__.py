"""The fit of muscle activations (and the postures they hold) to coil targets, frame by frame.

- :mod:`~artic_sim.fit.problem`: the per-frame problem (terms, bounds, scaling, cost);
  :mod:`~artic_sim.fit.options`: defaults and the Gauss-Newton stopping rules;
- :mod:`~artic_sim.fit.frame_terms`: its terms compiled to C, found again through an on-disk index;
- :mod:`~artic_sim.fit.gauss_newton`: the reduced Gauss-Newton frame solver (numpy reference);
  :mod:`~artic_sim.fit.box_qp`: its box QP; :mod:`~artic_sim.fit.native`: both in C (csrc/);
- :mod:`~artic_sim.fit.nlp`: the full NLP with IPOPT (the fallback) or sqpmethod;
- :mod:`~artic_sim.fit.fitter`: :class:`ActivationFitter`, every frame of a clip;
- :mod:`~artic_sim.fit.api`: the entry points; :mod:`~artic_sim.fit.result`: :class:`FitResult`, :func:`save_fit`.
"""

import importlib

# the entry points, each from its module, imported on first use (PEP 562): the light modules
# (options, problem's defaults) then import without CasADi, so `artic --help` can show them
_EXPORTS = {
    "ActivationFitter": "fitter",
    "DEFAULT_GN_BUDGET": "options",
    "DEFAULT_UNREACHABLE_MM": "options",
    "FitResult": "result",
    "cached_fitter": "api",
    "fit_activations": "api",
    "fit_ema": "api",
    "initial_postures": "api",
    "save_fit": "result",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    globals()[name] = value  # found directly from now on
    return value
