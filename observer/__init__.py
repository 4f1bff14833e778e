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
