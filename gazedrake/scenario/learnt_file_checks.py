"""The checks of a learnt file before a trial loads it: the arm's policy
(``policy.q_file``) and the observation models (``perception.model_file``
and the detectors' own). A file cut short, empty, of another format or
format version, pickled, missing an array, of the wrong shape or dtype,
holding NaN or infinite values, a covariance that is not positive definite
or a negative count would otherwise fail deep inside the diagram's build
(a traceback) or, worse, load and run. Each refusal is one line naming the
file and what is wrong (``LearntFileError``, which the scenario check
turns into a ``ScenarioError`` naming the field).
"""

import json
import math
import zipfile
from pathlib import Path

import numpy as np

from gazedrake.arm_model.smdp import FORMAT_VERSION as POLICY_FORMAT_VERSION
from gazedrake.arm_model.smdp import N_OPTIONS, N_STATES, SmdpConfig
from gazedrake.perception.model.observation_model import FEATURE_NAMES
from gazedrake.perception.model.observation_model import FORMAT_VERSION as MODEL_FORMAT_VERSION


class LearntFileError(ValueError):
    """A learnt file that cannot be used; the message names the file."""


def check_policy_file(path) -> None:
    """Refuses a policy file (``smdp.save_q``'s) that ``smdp.load_q`` would
    fail on or whose Q values would mislead the arms."""
    with _open_npz(path) as data:
        _check_version(path, data, (POLICY_FORMAT_VERSION,))
        _array(path, data, "q", (N_STATES, N_OPTIONS))
        _array(path, data, "seed", ())
        try:
            SmdpConfig(**json.loads(str(_read(path, data, "config_json"))))
        except (TypeError, ValueError) as error:
            raise LearntFileError(f"{path}: config_json is not the policy's config ({error})") from error


def check_observation_model_file(path) -> None:
    """Refuses an observation-model file (``ObservationModel.save``'s) with
    a missing or misshapen array, values that are not finite, a covariance
    that is not positive definite or a negative count."""
    with _open_npz(path) as data:
        _check_version(path, data, (MODEL_FORMAT_VERSION,))
        edges = [_array(path, data, f"bin_edges_{k}", (None,)) for k in range(len(FEATURE_NAMES))]
        cells = math.prod(max(e.size - 1, 0) for e in edges)
        _array(path, data, "means", (cells, 2))
        _array(path, data, "eye_position", (3,))
        _check_covariances(path, _array(path, data, "covs", (cells, 2, 2)))
        counts = _array(path, data, "counts", (cells,))
        if np.any(counts < 0):
            raise LearntFileError(f"{path}: counts holds negative values")
        _array(path, data, "shared_fractions", (cells,))


def _open_npz(path):
    """The open ``.npz`` at ``path``; one line for an empty file, one that
    is no zip archive (cut short, or another kind of file renamed)."""
    path = Path(path)
    if path.stat().st_size == 0:
        raise LearntFileError(f"{path} is empty")
    if not zipfile.is_zipfile(path):
        raise LearntFileError(f"{path} is not a .npz archive (cut short, or another kind of file)")
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise LearntFileError(f"{path} is not a whole .npz archive: {error}") from error


def _present(path, data, name):
    if name not in data.files:
        raise LearntFileError(f"{path} has no array {name}")


def _read(path, data, name) -> np.ndarray:
    """Array ``name`` of ``data``; one line when it is missing, pickled or
    its bytes are cut short."""
    _present(path, data, name)
    try:
        return data[name]
    except ValueError as error:
        if "allow_pickle" in str(error):
            raise LearntFileError(f"{path}: {name} holds Python objects (pickled), which are not "
                                  "loaded") from error
        raise LearntFileError(f"{path}: {name} cannot be read: {error}") from error
    except (OSError, EOFError, zipfile.BadZipFile) as error:
        raise LearntFileError(f"{path}: {name} cannot be read (cut short?): {error}") from error


def _check_version(path, data, versions) -> int:
    value = _read(path, data, "format_version")
    if value.shape != () or value.dtype.kind not in "iu" or int(value) not in versions:
        raise LearntFileError(f"{path}: format version {value!s:.20}, expected {versions[-1]}")
    return int(value)


def _array(path, data, name, shape) -> np.ndarray:
    """Array ``name`` of ``data``: numbers, of ``shape`` (None: any length on
    that axis), every value finite."""
    value = _read(path, data, name)
    if value.dtype.kind not in "biuf":
        raise LearntFileError(f"{path}: {name} has dtype {value.dtype.str.lstrip('|')}, expected numbers")
    if value.ndim != len(shape) or any(w is not None and w != n for w, n in zip(shape, value.shape)):
        wanted = ", ".join("N" if w is None else str(w) for w in shape) + ("," if len(shape) == 1 else "")
        raise LearntFileError(f"{path}: {name} has shape {value.shape}, expected ({wanted})")
    if not np.all(np.isfinite(value)):
        raise LearntFileError(f"{path}: {name} holds NaN or infinite values")
    return value


def _check_covariances(path, covs):
    """Each cell's 2 x 2 covariance is symmetric and positive definite."""
    symmetric = np.isclose(covs[:, 0, 1], covs[:, 1, 0])
    determinant = covs[:, 0, 0] * covs[:, 1, 1] - covs[:, 0, 1] * covs[:, 1, 0]
    bad = np.flatnonzero(~symmetric | (covs[:, 0, 0] <= 0) | (determinant <= 0))
    if bad.size:
        raise LearntFileError(f"{path}: covs of cell {bad[0]} is not positive definite "
                              f"({bad.size} cells in all)")
