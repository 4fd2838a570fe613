"""A gaze policy learnt by reinforcement learning, run with numpy alone,
and ``LearntStrategy``, the gaze strategy that runs it.

The policy is trained in the Gymnasium environment (``rl.training``,
MaskablePPO's MLP on the flattened observation); what inference needs is
saved in a plain ``.npz`` (``save_policy``), so that running it needs
neither torch nor the RL library:

- the observation's layout: the keys of the environment's observation in
  the order they are flattened (``FLAT_KEYS``), each key's shape, the
  names of each key's features (``gaze_observation.OBSERVATION_FEATURES``,
  so that a file made for another feature order is refused, not misread),
  and the episode's duration and object slots the policy was trained for;
- the running normalisation the training applied to the flat observation
  (mean, variance, epsilon, clip): ``(x - mean) / sqrt(var + epsilon)``
  clipped to [-clip, clip], as Stable-Baselines3's ``VecNormalize``;
- the policy network's hidden layers (weights, biases) and activation, and
  its action layer: the logits of the actions.

The action is the masked argmax of the logits (the lowest action among
equal ones), the trained policy's deterministic choice; or, played as
trained (``LearntStrategy(sampled=True)``), a draw from the masked
softmax of the logits with the decision's own seeded generator
(``GazeProblem.rng``). Either way a trial of the learnt strategy is a
pure function of its seed like every other's. The value network is not
saved: inference does not need it.

``metadata`` (JSON text in the file) says how the policy was made: the
training seed, budget, sensitivities, times, library versions, and its
``label`` ("smoke" for a pipeline check, which is no result).
"""

import json
import zipfile
from pathlib import Path

import numpy as np

from gazedrake.decision.gaze_observation import OBSERVATION_FEATURES, SpaceLayout
from gazedrake.decision.policy_strategy import PolicyStrategy
from gazedrake.repository import RepositoryPath

POLICY_FORMAT = "gazedrake-gaze-policy"
POLICY_FORMAT_VERSION = 1
"""Written into every policy file and checked on loading: a file of another
format or version is refused, naming it."""

FLAT_KEYS = tuple(OBSERVATION_FEATURES)
"""The observation's keys in the order they are flattened: entities, arms,
search points, clock; each key's array in C order (row by row)."""

ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}
"""The hidden layers' activations inference knows (Stable-Baselines3's
policies use torch's Tanh by default, ReLU on request)."""


class PolicyFileError(ValueError):
    """A policy file that cannot be read as one: its message names the file
    and what is wrong."""


def flatten_observation(observation: dict, keys=FLAT_KEYS) -> np.ndarray:
    """The observation (key -> array) as one float32 vector, the arrays of
    ``keys`` in that order, each in C order."""
    return np.concatenate([np.asarray(observation[key], dtype=np.float32).reshape(-1) for key in keys])


def layout_shapes(layout: SpaceLayout) -> dict:
    """Each flattened key's shape for ``layout``, in ``FLAT_KEYS`` order."""
    shapes = layout.shapes()
    return {key: tuple(shapes[key]) for key in FLAT_KEYS}


def save_policy(path, *, layout: SpaceLayout, hidden_layers, activation: str, action_layer,
                normalisation: dict, metadata: dict) -> None:
    """Writes a policy file: ``hidden_layers`` a list of (weight (out, in),
    bias (out,)), ``action_layer`` one (weight (actions, in), bias),
    ``normalisation`` the flat observation's ``mean``, ``var``, ``epsilon``
    and ``clip``; ``metadata`` JSON-able (see the module docstring)."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {', '.join(ACTIVATIONS)}, got {activation!r}")
    shapes = layout_shapes(layout)
    arrays = {
        "format": np.array(POLICY_FORMAT), "format_version": np.array(POLICY_FORMAT_VERSION),
        "keys": np.array(FLAT_KEYS), "activation": np.array(activation),
        "object_slots": np.array(layout.object_slots), "search_points": np.array(layout.search_points),
        "duration": np.array(layout.duration), "metadata": np.array(json.dumps(metadata, sort_keys=True)),
        "hidden_layers": np.array(len(hidden_layers)),
        "observation_mean": np.asarray(normalisation["mean"], dtype=np.float64),
        "observation_var": np.asarray(normalisation["var"], dtype=np.float64),
        "observation_epsilon": np.array(float(normalisation["epsilon"])),
        "observation_clip": np.array(float(normalisation["clip"])),
    }
    for key in FLAT_KEYS:
        arrays[f"shape_{key}"] = np.array(shapes[key])
        arrays[f"features_{key}"] = np.array(OBSERVATION_FEATURES[key])
    for index, (weight, bias) in enumerate(hidden_layers):
        arrays[f"hidden_weight_{index}"], arrays[f"hidden_bias_{index}"] = np.asarray(weight), np.asarray(bias)
    arrays["action_weight"], arrays["action_bias"] = (np.asarray(array) for array in action_layer)
    np.savez(path, **arrays)


class LearntPolicy:
    """A saved gaze policy (``load``): ``policy(observation, action_mask)``
    gives the masked argmax of its logits, as ``PolicyStrategy`` calls it."""

    def __init__(self, *, path: Path, layout: SpaceLayout, shapes: dict, hidden_layers: list, activation: str,
                 action_layer: tuple, normalisation: dict, metadata: dict):
        self.path = path
        self.layout = layout
        self.shapes = shapes
        self.hidden_layers = hidden_layers
        self.activation = activation
        self.action_layer = action_layer
        self.normalisation = normalisation
        self.metadata = metadata

    @classmethod
    def load(cls, path) -> "LearntPolicy":
        """The policy saved at ``path`` (``save_policy``); ``PolicyFileError``
        naming the file for a missing, damaged or foreign one."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except FileNotFoundError:
            raise PolicyFileError(f"gaze policy file {path}: no such file") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
            raise PolicyFileError(f"gaze policy file {path}: not a readable .npz ({error})") from None
        try:
            return cls._from_arrays(path, arrays)
        except PolicyFileError:
            raise
        except KeyError as error:
            raise PolicyFileError(f"gaze policy file {path}: damaged, it lacks {error.args[0]!r}") from None
        except (ValueError, TypeError) as error:
            raise PolicyFileError(f"gaze policy file {path}: damaged, an array is not what it should be "
                                  f"({error})") from None

    @classmethod
    def _from_arrays(cls, path: Path, arrays: dict) -> "LearntPolicy":
        _check_format(path, arrays)
        layout = SpaceLayout(int(arrays["object_slots"]), int(arrays["search_points"]), float(arrays["duration"]))
        shapes = {str(key): tuple(int(n) for n in arrays[f"shape_{key}"]) for key in arrays["keys"]}
        hidden = [(arrays[f"hidden_weight_{i}"], arrays[f"hidden_bias_{i}"])
                  for i in range(int(arrays["hidden_layers"]))]
        normalisation = {"mean": arrays["observation_mean"], "var": arrays["observation_var"],
                         "epsilon": float(arrays["observation_epsilon"]), "clip": float(arrays["observation_clip"])}
        policy = cls(path=path, layout=layout, shapes=shapes, hidden_layers=hidden,
                     activation=str(arrays["activation"]),
                     action_layer=(arrays["action_weight"], arrays["action_bias"]),
                     normalisation=normalisation, metadata=json.loads(str(arrays["metadata"])))
        policy._check_consistent()
        return policy

    def _check_consistent(self) -> None:
        """The layout, the normalisation and the layers fit one another."""
        width = sum(int(np.prod(shape)) for shape in self.shapes.values())
        if self.shapes != layout_shapes(self.layout):
            self._refuse(f"its observation shapes {self.shapes} are not its layout's {layout_shapes(self.layout)}")
        if self.activation not in ACTIVATIONS:
            self._refuse(f"unknown activation {self.activation!r}; known: {', '.join(ACTIVATIONS)}")
        if self.normalisation["mean"].shape != (width,) or self.normalisation["var"].shape != (width,):
            self._refuse(f"its normalisation is not of the observation's {width} features")
        for weight, bias in [*self.hidden_layers, self.action_layer]:
            if weight.ndim != 2 or weight.shape[1] != width or bias.shape != (weight.shape[0],):
                self._refuse(f"a layer of shape {weight.shape} (bias {bias.shape}) does not take {width} inputs")
            width = weight.shape[0]
        if width != self.layout.actions:
            self._refuse(f"it has {width} logits for {self.layout.actions} actions")

    def _refuse(self, why: str):
        raise PolicyFileError(f"gaze policy file {self.path}: {why}")

    @property
    def label(self) -> str:
        """How the policy was made ("smoke" for a pipeline check)."""
        return str(self.metadata.get("label", ""))

    def logits(self, observation: dict) -> np.ndarray:
        """(actions,) the network's logits for ``observation`` (key -> array
        as the environment gives it)."""
        for key, shape in self.shapes.items():
            if np.shape(observation[key]) != shape:
                self._refuse_observation(key, np.shape(observation[key]), shape)
        x = self.normalised(flatten_observation(observation, tuple(self.shapes)))
        activation = ACTIVATIONS[self.activation]
        for weight, bias in self.hidden_layers:
            x = activation(weight @ x + bias)
        weight, bias = self.action_layer
        return weight @ x + bias

    def normalised(self, flat: np.ndarray) -> np.ndarray:
        """The flat observation as the network was trained on it."""
        n = self.normalisation
        return np.clip((flat - n["mean"]) / np.sqrt(n["var"] + n["epsilon"]), -n["clip"], n["clip"])

    def __call__(self, observation: dict, action_mask: np.ndarray) -> int:
        """The valid action of largest logit (``action_mask`` nonzero for
        the valid ones)."""
        return int(np.argmax(self._masked_logits(observation, action_mask)))

    def probabilities(self, observation: dict, action_mask: np.ndarray) -> np.ndarray:
        """(actions,) the policy's action distribution: the softmax of the
        logits over the valid actions, zero on the masked ones, as
        MaskablePPO samples it in training."""
        logits = self._masked_logits(observation, action_mask)
        weights = np.exp(logits - logits.max())
        return weights / weights.sum()

    def sample(self, observation: dict, action_mask: np.ndarray, rng: np.random.Generator) -> int:
        """A valid action drawn from ``probabilities`` with ``rng``."""
        probabilities = self.probabilities(observation, action_mask)
        return int(rng.choice(probabilities.size, p=probabilities))

    def _masked_logits(self, observation: dict, action_mask: np.ndarray) -> np.ndarray:
        """The logits, -inf on the masked actions; ValueError if none is valid."""
        valid = np.asarray(action_mask).astype(bool)
        if not valid.any():
            raise ValueError("no valid action: the mask is all zeros")
        return np.where(valid, self.logits(observation), -np.inf)

    def _refuse_observation(self, key: str, got: tuple, expected: tuple):
        raise ValueError(f"gaze policy {self.path} was trained on {key} of shape {expected}, this trial's is "
                         f"{got}: the scenario has other search points or object slots than its training had")


def _check_format(path: Path, arrays: dict) -> None:
    """The file's format, version and feature names are this code's."""
    found = str(arrays.get("format", "none"))
    if found != POLICY_FORMAT:
        raise PolicyFileError(f"gaze policy file {path}: not a gaze policy (format {found!r}, "
                              f"expected {POLICY_FORMAT!r})")
    version = int(arrays["format_version"])
    if version != POLICY_FORMAT_VERSION:
        raise PolicyFileError(f"gaze policy file {path}: format version {version}, this code reads version "
                              f"{POLICY_FORMAT_VERSION}: train the policy again with scripts/train_gaze_policy.py")
    for key in arrays["keys"]:
        if tuple(arrays[f"features_{key}"]) != OBSERVATION_FEATURES.get(str(key)):
            raise PolicyFileError(f"gaze policy file {path}: its {key} features are not the observation's "
                                  f"(the observation's layout changed since it was trained): train it again")


class LearntStrategy(PolicyStrategy):
    """The gaze strategy of a learnt policy: its observations laid out for
    the episode duration and object slots it was trained on. ``model_file``
    relative to the repository, or absolute; ``sampled``: each action drawn
    from the policy's distribution with the decision's seeded generator
    (the policy as trained), else its masked argmax."""

    deliberates = False

    def __init__(self, *, model_file: str, sampled: bool = False):
        policy = LearntPolicy.load(RepositoryPath(model_file))
        super().__init__(policy=policy, duration=policy.layout.duration,
                         object_slots=policy.layout.object_slots, name="learnt")
        self._sampled = bool(sampled)

    def _act(self, observation: dict, mask: np.ndarray, problem) -> int:
        if self._sampled:
            return self._policy.sample(observation, mask, problem.rng)
        return self._policy(observation, mask)
