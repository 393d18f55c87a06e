"""A LeRobot checkpoint folder, found, checked and loaded, every fault named in one line.

``policy-eval`` loads the policy before it ingests the object or builds the environment, so a
checkpoint that cannot be used (a folder without a policy, a ``config.json`` cut off by a full
disk or an interrupted copy, a policy type this lerobot does not know, damaged or mismatched
weights, missing processors) is a ``UserError`` that names the file and says what is wrong,
not a traceback from json, draccus, safetensors or torch minutes into the run. Each file is
checked before lerobot reads it, because lerobot's own errors rarely name the file;
``check_features`` then compares the policy's inputs and outputs with the environment's before
the first rollout.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.util.errors import UserError

CONFIG, WEIGHTS = "config.json", "model.safetensors"
PROCESSORS = ("policy_preprocessor.json", "policy_postprocessor.json")
RETRAIN = "copy the checkpoint again, or retrain"


@dataclass(frozen=True)
class LoadedPolicy:
    """A policy ready to roll out: the folder it came from, the model, its processors."""

    path: Path
    policy: Any
    pre: Any
    post: Any
    config: Any


def _first_line(exc: BaseException, limit: int = 160) -> str:
    """The gist of a library's error, short enough for the one line a user reads."""
    text = str(exc).strip()
    line = text.splitlines()[0] if text else type(exc).__name__
    return line if len(line) <= limit else line[:limit - 1] + "…"


def _read_json(file: Path) -> Any:
    """``file``'s JSON, or a ``UserError`` saying the file is cut off or not JSON."""
    try:
        return json.loads(file.read_bytes().decode("utf-8"))
    except json.JSONDecodeError as exc:
        raise UserError(f"{file} is cut off or not JSON ({exc.msg} at line {exc.lineno}, "
                        f"column {exc.colno}); {RETRAIN}") from None
    except (UnicodeDecodeError, OSError) as exc:
        raise UserError(f"{file} cannot be read as JSON text ({_first_line(exc)})") from None


def pretrained_dir(path: Path) -> Path:
    """The folder holding ``config.json`` and the weights: ``path`` itself, its
    ``pretrained_model/`` (a checkpoint) or ``checkpoints/last/pretrained_model/`` (a
    ``lerobot-train`` output folder).

    Raises:
        UserError: ``path`` is missing, a file, or none of those folders holds a policy.
    """
    path = Path(path)
    if not path.exists():
        raise UserError(f"no LeRobot policy in {path}: no such folder")
    if not path.is_dir():
        raise UserError(f"no LeRobot policy in {path}: it is a file; give the checkpoint "
                        f"folder (the one holding {CONFIG} and {WEIGHTS})")
    for candidate in (path, path / "pretrained_model",
                      path / "checkpoints" / "last" / "pretrained_model"):
        if (candidate / CONFIG).is_file():
            return candidate
    raise UserError(f"no LeRobot policy in {path} (no {CONFIG} there, in pretrained_model/ "
                    f"or in checkpoints/last/pretrained_model/)")


def read_config_json(path: Path) -> dict:
    """``config.json`` as a dict with a known policy ``type``, read before draccus parses it.

    Raises:
        UserError: the file is cut off, not JSON, not an object, or its type is unknown.
    """
    import lerobot.policies.factory  # noqa: F401 - registers every policy type's config
    from lerobot.configs.policies import PreTrainedConfig

    file = path / CONFIG
    data = _read_json(file)
    if not isinstance(data, dict) or not isinstance(data.get("type"), str):
        raise UserError(f"{file} is not a LeRobot policy config (no policy \"type\" in it)")
    known = sorted(PreTrainedConfig.get_known_choices())
    if data["type"] not in known:
        raise UserError(f"{file}: unknown policy type {data['type']!r}; this lerobot knows "
                        f"{', '.join(known)}")
    return data


def load_config(path: Path, device: str) -> Any:
    """The policy's ``PreTrainedConfig``, on ``device``.

    Raises:
        UserError: ``config.json`` is damaged, of an unknown type, or does not fit its type.
    """
    import draccus
    from lerobot.configs.policies import PreTrainedConfig

    kind = read_config_json(path)["type"]
    try:
        config = PreTrainedConfig.from_pretrained(path)
    except (draccus.utils.ParsingError, ValueError, TypeError) as exc:
        raise UserError(f"{path / CONFIG} does not fit a LeRobot {kind!r} policy config "
                        f"({_first_line(exc)}); {RETRAIN}") from None
    config.device = device
    return config


def _tensor_names(file: Path, what: str) -> set[str]:
    """The tensor names a safetensors file holds, read from its header (no tensor loaded)."""
    from safetensors import SafetensorError, safe_open

    if not file.is_file():
        raise UserError(f"{file} is missing: the checkpoint has no {what}; {RETRAIN}")
    try:
        with safe_open(str(file), framework="pt") as handle:
            return set(handle.keys())
    except (SafetensorError, OSError) as exc:
        raise UserError(f"{file} is damaged: not a complete safetensors file "
                        f"({_first_line(exc)}); {RETRAIN}") from None


def weight_names(path: Path) -> set[str]:
    """The tensor names ``model.safetensors`` holds.

    Raises:
        UserError: the file is missing, cut off or not a safetensors file.
    """
    return _tensor_names(path / WEIGHTS, "weights")


def check_processors(path: Path) -> None:
    """The processors' files are there and whole: each ``policy_*processor.json`` and the
    normalisation statistics (``.safetensors``) it names; lerobot would look for a missing one
    on the Hugging Face Hub, and report that instead.

    Raises:
        UserError: a file missing, cut off or damaged (named).
    """
    for name in PROCESSORS:
        if not (path / name).is_file():
            raise UserError(f"{path / name} is missing: the checkpoint lacks its normalisation "
                            f"(lerobot-train saves it beside the weights); {RETRAIN}")
        data = _read_json(path / name)
        steps = data.get("steps") if isinstance(data, dict) else None
        if not isinstance(steps, list) or not all(isinstance(s, dict) for s in steps):
            raise UserError(f"{path / name} is not a LeRobot processor (no list of steps)")
        for step in steps:
            if isinstance(step.get("state_file"), str):
                _tensor_names(path / step["state_file"], f"normalisation for {name}")


def _model(path: Path, config: Any, names: set[str]) -> Any:
    """The policy with its weights, every weight the model has found in the file (lerobot
    loads non-strictly, so weights of another model would otherwise leave it untrained)."""
    from lerobot.policies.factory import get_policy_class

    file = path / WEIGHTS
    try:
        policy = get_policy_class(config.type).from_pretrained(path, config=config)
    except (ImportError, NotImplementedError) as exc:
        raise UserError(f"policy type {config.type!r} of {path / CONFIG} cannot be loaded by "
                        f"this install ({_first_line(exc)})") from None
    except RuntimeError as exc:  # load_state_dict: a tensor's shape differs from the config's
        if "loading state_dict" not in str(exc):
            raise
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        detail = lines[1] if len(lines) > 1 else _first_line(exc)
        raise UserError(f"{file} does not match {path / CONFIG} ({detail}); the weights come "
                        f"from another model or config") from None
    state = policy.state_dict()
    present = {state[name].data_ptr() for name in names & state.keys()}
    missing = sorted(n for n in state if n not in names and state[n].data_ptr() not in present)
    if missing:
        raise UserError(f"{file} lacks {len(missing)} of the policy's {len(state)} weights "
                        f"(e.g. {missing[0]}); the weights come from another model or config")
    return policy


def _processors(path: Path, config: Any, device: str) -> tuple[Any, Any]:
    """The pre- and postprocessor, their files checked by ``check_processors`` first."""
    from lerobot.policies.factory import make_pre_post_processors

    try:
        return make_pre_post_processors(
            config, pretrained_path=str(path),
            preprocessor_overrides={"device_processor": {"device": device}})
    except Exception as exc:  # noqa: BLE001 - json, safetensors, lerobot's own: all mean damage
        raise UserError(f"the processors of {path} ({', '.join(PROCESSORS)} and the "
                        f".safetensors they name) cannot be loaded ({type(exc).__name__}: "
                        f"{_first_line(exc)}); {RETRAIN}") from None


def _check_cameras(path: Path, config: Any) -> None:
    """The policy looks through cameras the environment has (``pipeline.sim.cameras``)."""
    from pipeline.sim.cameras import CAMERAS

    prefix = "observation.images."
    unknown = [k[len(prefix):] for k in config.input_features
               if k.startswith(prefix) and k[len(prefix):] not in CAMERAS]
    if unknown:
        raise UserError(f"the policy in {path} looks through camera(s) {', '.join(unknown)}, "
                        f"which the environment does not have (it has {', '.join(CAMERAS)})")


def load_policy(checkpoint: Path, device: str = "cpu") -> LoadedPolicy:
    """The checkpoint's policy in eval mode on ``device``, with its processors; every file is
    checked first, so that a bad checkpoint stops the command before anything else runs.

    Raises:
        UserError: the checkpoint is missing, incomplete or damaged (the file is named).
    """
    path = pretrained_dir(Path(checkpoint))
    config = load_config(path, device)
    names = weight_names(path)
    check_processors(path)  # all files before the model is built
    _check_cameras(path, config)
    policy = _model(path, config, names)
    policy.eval()
    pre, post = _processors(path, config, device)
    return LoadedPolicy(path, policy, pre, post, config)


def check_features(loaded: LoadedPolicy, observation_space: Any, action_space: Any,
                   robot: str) -> None:
    """The policy's inputs and action have the environment's shapes (a policy trained on
    another robot's data would otherwise fail at its first step, mid-evaluation).

    Raises:
        UserError: an input the environment does not give, or a shape that differs.
    """
    given = {key: tuple(space.shape) for key, space in observation_space.spaces.items()}
    for key, feature in loaded.config.input_features.items():
        shape = tuple(feature.shape)
        if key.startswith("observation.images."):  # lerobot's (C, H, W), ours (H, W, C)
            shape = (*shape[1:], *shape[:1])
        if key not in given:
            raise UserError(f"the policy in {loaded.path} reads {key}, which the {robot} "
                            f"environment does not give (it gives {', '.join(sorted(given))})")
        if shape != given[key]:
            # Before the object's size joined it, the environment state was its pose alone.
            older = (key == "observation.environment_state" and shape == (7,)
                     and given[key] == (10,))
            cause = ("on a dataset exported before the environment state held the object's "
                     "size (its pose alone, 7 values)? Export the dataset again and retrain"
                     if older else "on another robot's data?")
            raise UserError(f"the policy in {loaded.path} expects {key} of shape {shape}, the "
                            f"{robot} environment gives {given[key]}: was it trained {cause}")
    for key, feature in loaded.config.output_features.items():
        if key == "action" and tuple(feature.shape) != tuple(action_space.shape):
            raise UserError(f"the policy in {loaded.path} outputs actions of shape "
                            f"{tuple(feature.shape)}, the {robot} environment takes "
                            f"{tuple(action_space.shape)}")


TRAIN_CONFIG = "train_config.json"  #: lerobot-train's record of the run, beside the weights


def trained_layout(loaded: LoadedPolicy, cfg: Any) -> Any:
    """The layout the policy was trained in: the robot's own LeRobot layout (its YAML's
    ``lerobot:`` block, the only one our export writes for such a robot) unless lerobot-train's
    ``train_config.json`` names a dataset on this machine in another one; None: ours (radians,
    the gripper command, 24 Hz). The two have the same shapes on the SO-101, so a policy run
    in the wrong one would fail without a word."""
    block = getattr(cfg, "lerobot", None)
    if block is None:
        return None
    try:
        train = json.loads((loaded.path / TRAIN_CONFIG).read_text())
        info = json.loads((Path(train["dataset"]["root"]) / "meta" / "info.json").read_text())
    except (OSError, ValueError, KeyError, TypeError):
        return block
    return block if (info.get("robot_type"), info.get("fps")) == (block.robot_type,
                                                                  block.fps) else None
