"""The arrays of one closed-loop run: what the metrics, the Rerun log and the report read.

One :class:`RunRecord` is produced by :func:`testbed.run.pipeline.run_scenario`; every consumer
(metrics, ``testbed.recording`` for Rerun, ``testbed.report``) reads it and nothing else,
so the numbers in ``summary.json``, the ``.rrd`` and the figures are the same numbers.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from testbed.errors import BadInputError
from testbed.plant.signals import FaultChannel, FaultWindow
from testbed.scenario.faults import FAULT_KINDS
from testbed.typed_json import OPTIONAL, JsonSection

__all__ = ["ARRAY_NAMES", "CONTROL_SIGNALS", "RunRecord"]

#: The signals of each closed loop a record keeps (``[control]``): the reference ``r``,
#: the link angle delivered to the controller (with the sensor fault), the plant's true
#: link angle, the voltage sent to the motor ``u`` (C5) and the command ``u_cmd`` (C4).
CONTROL_SIGNALS = ("reference", "link_measured", "link_true", "u", "u_cmd")

ARRAY_NAMES = ("t", "u", "z_true", "z_est", "f_true", "f_est", "y", "y_est", "mu_true",
               "mu_est", "qpos")
"""The arrays of a ``record.npz``, besides its ``labels``."""

_NAME_LABELS = ("state_names", "state_units", "fault_names", "fault_units", "output_names",
                "input_names")

@dataclass
class RunRecord:
    """Sampled signals of a run, one row per observer sample ``k`` (time ``t[k] = k T``).

    Shapes: ``N`` samples, ``n`` descriptor states, ``nf`` faults, ``p`` outputs,
    ``m`` inputs, ``q`` rules.

    Attributes
    ----------
    t : (N,) simulation time in seconds.
    u : (N, m) input applied (volts) over ``[t_k, t_k + T)``, before the actuator fault.
    z_true : (N, n) descriptor state of the MuJoCo plant at ``t_k``: angles, velocities,
        accelerations.
    z_est : (N, n) observer estimate ``[X1h_k (differential part); X2h_k]``.
    f_true : (N, nf) injected fault values (actuator then sensor), as the observer
        should see them (e.g. a stuck sensor's effective additive offset).
    f_est : (N, nf) observer fault estimates.
    y : (N, p) measured outputs handed to the observer (faults, noise, NaN for drops).
    y_est : (N, p) output estimate ``yh_k``.
    mu_true : (N, q) rule weights from the true state.
    mu_est : (N, q) rule weights from the estimate (what the observer uses).
    qpos : (N, nq) MuJoCo ``qpos`` at each sample, for the 3D view.
    state_names, state_units, fault_names, fault_units, output_names, input_names :
        labels, aligned with the columns above.
    windows : list of FaultWindow
    meta : dict
        JSON-serialisable: scenario name and path, mjcf path, synthesis method, beta,
        gains, pass/fail, seed.
    fault_channels : tuple of str
        The channel (``"actuator"``, ``"sensor"``) of each column of ``f_true``/``f_est``,
        aligned with ``fault_names``: the one place a fault's channel is stored (a window
        names its fault, whose column has the channel); empty when the builder did not
        give them.
    """

    t: np.ndarray
    u: np.ndarray
    z_true: np.ndarray
    z_est: np.ndarray
    f_true: np.ndarray
    f_est: np.ndarray
    y: np.ndarray
    y_est: np.ndarray
    mu_true: np.ndarray
    mu_est: np.ndarray
    qpos: np.ndarray
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    fault_names: tuple[str, ...]
    fault_units: tuple[str, ...]
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    windows: list[FaultWindow] = field(default_factory=list)
    meta: dict = field(default_factory=dict)
    fault_channels: tuple[str, ...] = ()
    #: Baseline estimators on the same samples: ``name -> (z_est, f_est)``, shaped like
    #: ``z_est`` and ``f_est`` (testbed.estimators).
    baselines: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    #: ``[control]``: each closed loop's signals, ``accommodate value -> {signal: (N,)}``
    #: (:data:`CONTROL_SIGNALS`), the accommodated loop first; stored as
    #: ``control_<i>_<signal>`` with the loops' names in the labels.
    control: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    #: Alarms of ``[detection]`` per estimator (``"ts"`` and the baselines): ``name ->``
    #: (N, nf) bool, columns as ``fault_names``; empty without ``[detection]``.
    alarms: dict[str, np.ndarray] = field(default_factory=dict)
    #: The thresholds the alarms used: ``name -> fault -> threshold`` (with ``alarms``).
    alarm_thresholds: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples ``N``."""
        return int(self.t.shape[0])

    def fault_channel(self, name: str) -> str | None:
        """The channel of fault ``name`` (:attr:`fault_channels`); None when not given."""
        if name in self.fault_names and len(self.fault_channels) == len(self.fault_names):
            return self.fault_channels[self.fault_names.index(name)]
        return None

    def save_npz(self, path) -> None:
        """Write the arrays and labels to ``path`` (``.npz``), for the report and tests.

        Stored, not deflated: the float signals do not compress (2.17 MB deflated against
        2.46 MB stored for the paper scenario) and deflating them took 0.1 s of a 1.5 s
        run (measured 2026-12-16); :meth:`load_npz` reads either."""
        labels = _Labels(
            **{name: list(getattr(self, name)) for name in _NAME_LABELS},
            windows=[_WindowLabel(**w.__dict__) for w in self.windows],
            meta=self.meta,
            fault_channels=list(self.fault_channels) or None,
            baselines=list(self.baselines) or None,
            control=list(self.control) or None,
            alarms=list(self.alarms) or None,
            alarm_thresholds=self.alarm_thresholds or None,
        )
        arrays = {name: getattr(self, name) for name in ARRAY_NAMES}
        for name, (z_est, f_est) in self.baselines.items():
            arrays[f"{name}_z_est"], arrays[f"{name}_f_est"] = z_est, f_est
        for i, signals in enumerate(self.control.values()):
            arrays.update({f"control_{i}_{key}": signals[key] for key in CONTROL_SIGNALS})
        for name, a in self.alarms.items():
            arrays[f"{name}_alarms"] = np.asarray(a, dtype=bool)
        np.savez(path, **arrays, labels=json.dumps(labels.to_dict()))

    @classmethod
    def load_npz(cls, path) -> RunRecord:
        """Read a record written by :meth:`save_npz`, checking what it holds.

        Raises
        ------
        BadInputError
            One line naming the file: not an ``.npz``, an array missing, not numeric or of
            the wrong shape, labels that are not the expected JSON.
        """
        path = Path(path)
        arrays, labels_text, files = _read_npz(path)
        try:
            raw = json.loads(labels_text)
        except json.JSONDecodeError as exc:
            raise BadInputError(f"{path}: labels: not valid JSON ({exc.msg})") from None
        labels = _Labels.from_dict(raw, source=f"{path}: labels")
        _check_no_other_arrays(path, files, labels.baselines or [], labels.control or [],
                               labels.alarms or [])
        baselines = _read_baselines(path, labels.baselines or [])
        control = _read_control(path, labels.control or [])
        alarms = _read_alarms(path, labels.alarms or [])
        windows = [FaultWindow(**w.__dict__) for w in labels.windows]
        channels = tuple(labels.fault_channels or ())
        record = cls(
            **arrays,
            **{name: tuple(getattr(labels, name)) for name in _NAME_LABELS},
            windows=windows,
            meta=labels.meta,
            fault_channels=channels,
            baselines=baselines,
            control=control,
            alarms=alarms,
            alarm_thresholds=labels.alarm_thresholds or {},
        )
        _check_shapes(record, path)
        for name, a in alarms.items():
            if a.shape != record.f_est.shape:
                raise BadInputError(f"{path}: {name}_alarms: expected shape {record.f_est.shape}"
                                    f", got {a.shape}")
        for name, (z_est, f_est) in baselines.items():
            if z_est.shape != record.z_est.shape or f_est.shape != record.f_est.shape:
                raise BadInputError(f"{path}: {name}_z_est, {name}_f_est: expected shapes "
                                    f"{record.z_est.shape} and {record.f_est.shape}")
        return record


@dataclass
class _WindowLabel(JsonSection):
    """A :class:`FaultWindow` as stored in the labels (its channel is its fault's)."""

    name: str
    kind: Literal[FAULT_KINDS]
    onset_s: float
    end_s: float
    magnitude: float


@dataclass
class _Labels(JsonSection):
    """The ``labels`` entry of a ``record.npz``: names, units, windows and meta."""

    state_names: list[str]
    state_units: list[str]
    fault_names: list[str]
    fault_units: list[str]
    output_names: list[str]
    input_names: list[str]
    windows: list[_WindowLabel]
    meta: dict[str, Any]
    fault_channels: list[FaultChannel] | None = field(default=None, metadata=OPTIONAL)
    baselines: list[str] | None = field(default=None, metadata=OPTIONAL)
    control: list[str] | None = field(default=None, metadata=OPTIONAL)
    alarms: list[str] | None = field(default=None, metadata=OPTIONAL)
    alarm_thresholds: dict[str, dict[str, float]] | None = field(default=None, metadata=OPTIONAL)


def _read_alarms(path: Path, names: list[str]) -> dict[str, np.ndarray]:
    """The ``<name>_alarms`` arrays a record's labels announce (bool, one per estimator)."""
    out = {}
    with np.load(path, allow_pickle=False) as data:
        for name in names:
            key = f"{name}_alarms"
            if key not in data.files:
                raise BadInputError(f"{path}: lacks the array {key!r}")
            if data[key].dtype != bool:
                raise BadInputError(f"{path}: {key}: expected a boolean array, got dtype "
                                    f"{data[key].dtype}")
            out[name] = data[key]
    return out


def _read_baselines(path: Path, names: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The baselines' ``(z_est, f_est)`` arrays a record's labels announce."""
    out = {}
    with np.load(path, allow_pickle=False) as data:
        for name in names:
            keys = (f"{name}_z_est", f"{name}_f_est")
            missing = [k for k in keys if k not in data.files]
            if missing:
                raise BadInputError(f"{path}: lacks the array {missing[0]!r}")
            z_est, f_est = (data[k] for k in keys)
            if z_est.dtype.kind != "f" or f_est.dtype.kind != "f":
                raise BadInputError(f"{path}: {keys[0]}: expected a float array")
            out[name] = (z_est, f_est)
    return out


def _read_control(path: Path, names: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Each closed loop's signals a record's labels announce (one row per sample)."""
    out = {}
    with np.load(path, allow_pickle=False) as data:
        n = data["t"].shape[0]
        for i, name in enumerate(names):
            signals = {}
            for key in CONTROL_SIGNALS:
                array = f"control_{i}_{key}"
                if array not in data.files:
                    raise BadInputError(f"{path}: lacks the array {array!r}")
                if data[array].dtype.kind != "f" or data[array].shape != (n,):
                    raise BadInputError(f"{path}: {array}: expected a float array of shape "
                                        f"({n},)")
                signals[key] = data[array]
            out[name] = signals
    return out


def _check_no_other_arrays(path: Path, files: list[str], baselines: list[str],
                           control: list[str], alarms: list[str] = ()) -> None:
    """A record holds :data:`ARRAY_NAMES`, ``labels``, its baselines' arrays, its closed
    loops' (``control_<i>_<signal>``) and the alarms its labels name (``<name>_alarms``),
    nothing else: an unknown array (of any dtype; an object array is never unpickled) is
    refused, as ``summary.json`` refuses an unknown field."""
    known = {*ARRAY_NAMES, "labels",
             *(f"{name}_{kind}" for name in baselines for kind in ("z_est", "f_est")),
             *(f"control_{i}_{key}" for i in range(len(control)) for key in CONTROL_SIGNALS),
             *(f"{name}_alarms" for name in alarms)}
    unknown = [name for name in files if name not in known]
    if unknown:
        raise BadInputError(f"{path}: {unknown[0]}: unknown array (a record holds "
                            f"{', '.join(ARRAY_NAMES)}, labels and the arrays of the "
                            f"baselines its labels name)")


def _read_npz(path: Path) -> tuple[dict[str, np.ndarray], str, list[str]]:
    """The numeric arrays, the labels text and the names of every entry of a ``record.npz``."""
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise BadInputError(f"{path}: not an .npz archive (a single array)")
        with data:
            for name in (*ARRAY_NAMES, "labels"):
                if name not in data.files:
                    raise BadInputError(f"{path}: lacks the array {name!r}")
            arrays = {name: data[name] for name in ARRAY_NAMES}
            labels = data["labels"]
            files = list(data.files)
    except BadInputError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise BadInputError(f"{path}: not a readable record.npz: {' '.join(str(exc).split())}") \
            from None
    for name, a in arrays.items():
        if a.dtype.kind not in "fiu":
            raise BadInputError(f"{path}: {name}: expected a numeric array, got dtype {a.dtype}")
    if labels.dtype.kind != "U" or labels.ndim != 0:
        raise BadInputError(f"{path}: labels: expected one string, got dtype {labels.dtype} "
                            f"shape {labels.shape}")
    return arrays, str(labels), files


def _check_shapes(record: RunRecord, path: Path) -> None:
    """Every array has one row per sample and one column per label."""
    n = record.t.shape[0] if record.t.ndim == 1 else -1
    if n < 1:
        raise BadInputError(f"{path}: t: expected a non-empty 1-D array, got shape "
                            f"{record.t.shape}")
    columns = {"u": len(record.input_names), "z_true": len(record.state_names),
               "z_est": len(record.state_names), "f_true": len(record.fault_names),
               "f_est": len(record.fault_names), "y": len(record.output_names),
               "y_est": len(record.output_names), "mu_true": None, "mu_est": None,
               "qpos": None}
    for name, width in columns.items():
        a = getattr(record, name)
        if a.ndim != 2 or a.shape[0] != n or (width is not None and a.shape[1] != width):
            want = f"({n}, {width if width is not None else 'any'})"
            raise BadInputError(f"{path}: {name}: expected shape {want}, got {a.shape}")
    if record.mu_true.shape != record.mu_est.shape:
        raise BadInputError(f"{path}: mu_est: expected shape {record.mu_true.shape} (as "
                            f"mu_true), got {record.mu_est.shape}")
    for label in ("state_units", "fault_units"):
        names = "state_names" if label == "state_units" else "fault_names"
        if len(getattr(record, label)) != len(getattr(record, names)):
            raise BadInputError(f"{path}: labels: {label}: expected one per {names}")
    if record.fault_channels and len(record.fault_channels) != len(record.fault_names):
        raise BadInputError(f"{path}: labels: fault_channels: expected one per fault_names")
    for w in record.windows:
        if w.name not in record.fault_names:
            raise BadInputError(f"{path}: labels: windows: fault {w.name!r} is not one of "
                                f"fault_names {list(record.fault_names)}")
