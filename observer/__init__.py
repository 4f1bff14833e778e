"""Fuzzy fault-estimation observers for discrete-time Takagi-Sugeno singular models.

Plain mathematics (numpy, cvxpy): this package knows nothing of MuJoCo.

Typical use::

    from observer import DescriptorTSModel, augmented_model, synthesize, FuzzyObserver
    aug = augmented_model(model)                 # eq. (7)-(16)
    result = synthesize(aug, method="decay", beta=0.9)
    obs = FuzzyObserver(aug, result.gains, premise)
    traj = obs.run(u, y)                         # eq. (17)

A bad argument of any public function raises a subclass of :class:`ObserverError` (each
also a built-in ``ValueError``, ``TypeError``, ``RuntimeError`` or ``FloatingPointError``,
see :mod:`observer.exceptions`) whose message starts with the argument's name; no NaN is
returned silently.
"""

from typing import TYPE_CHECKING

from observer.lazy import lazy_attributes

if TYPE_CHECKING:  # the names as the tools see them; at run time: __getattr__
    from observer.assumptions import AssumptionReport, RuleCheck, check_assumptions
    from observer.bias import steady_state_bias
    from observer.certify import Certificate, certified_decay, largest_certified_region
    from observer.decomposition import (
        AugmentedModel,
        ReducedModel,
        augment,
        augmented_model,
        decompose,
    )
    from observer.estimator import FuzzyObserver, ObserverTrajectory, PremiseFunction
    from observer.exceptions import (
        ArgumentTypeError,
        AssumptionError,
        DimensionError,
        DivergenceError,
        ModelError,
        ModelFileError,
        ObserverError,
        ParameterError,
        SignalError,
        SynthesisError,
    )
    from observer.io import load_mean_value_vertices, load_model, save_model_npz
    from observer.model import DescriptorTSModel
    from observer.synthesis import METHODS, SynthesisResult, lmi_blocks, synthesize

#: Where each public name lives: imported on first use (PEP 562), so that importing
#: ``observer.vocabulary`` or ``observer.exceptions`` alone (the CLI's ``--help``)
#: does not import numpy, scipy and every LMI family.
_LAZY = {
    "AssumptionReport": "observer.assumptions",
    "RuleCheck": "observer.assumptions",
    "check_assumptions": "observer.assumptions",
    "steady_state_bias": "observer.bias",
    "Certificate": "observer.certify",
    "certified_decay": "observer.certify",
    "largest_certified_region": "observer.certify",
    "AugmentedModel": "observer.decomposition",
    "ReducedModel": "observer.decomposition",
    "augment": "observer.decomposition",
    "augmented_model": "observer.decomposition",
    "decompose": "observer.decomposition",
    "FuzzyObserver": "observer.estimator",
    "ObserverTrajectory": "observer.estimator",
    "PremiseFunction": "observer.estimator",
    "ArgumentTypeError": "observer.exceptions",
    "AssumptionError": "observer.exceptions",
    "DimensionError": "observer.exceptions",
    "DivergenceError": "observer.exceptions",
    "ModelError": "observer.exceptions",
    "ModelFileError": "observer.exceptions",
    "ObserverError": "observer.exceptions",
    "ParameterError": "observer.exceptions",
    "SignalError": "observer.exceptions",
    "SynthesisError": "observer.exceptions",
    "load_mean_value_vertices": "observer.io",
    "load_model": "observer.io",
    "save_model_npz": "observer.io",
    "DescriptorTSModel": "observer.model",
    "METHODS": "observer.synthesis",
    "SynthesisResult": "observer.synthesis",
    "lmi_blocks": "observer.synthesis",
    "synthesize": "observer.synthesis",
}

__all__ = [
    "METHODS",
    "ArgumentTypeError",
    "AssumptionError",
    "AssumptionReport",
    "AugmentedModel",
    "Certificate",
    "DescriptorTSModel",
    "DimensionError",
    "DivergenceError",
    "FuzzyObserver",
    "ModelError",
    "ModelFileError",
    "ObserverError",
    "ObserverTrajectory",
    "ParameterError",
    "PremiseFunction",
    "ReducedModel",
    "RuleCheck",
    "SignalError",
    "SynthesisError",
    "SynthesisResult",
    "augment",
    "augmented_model",
    "certified_decay",
    "check_assumptions",
    "decompose",
    "largest_certified_region",
    "lmi_blocks",
    "load_mean_value_vertices",
    "load_model",
    "save_model_npz",
    "steady_state_bias",
    "synthesize",
]


__getattr__ = lazy_attributes(__name__, globals(), _LAZY)


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
