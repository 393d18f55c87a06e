"""What a hand family is: the interface every family implements, and what the families share.

A family turns the hand keys of a robot description into a loaded model's hand: how the model
file is made and loaded, which joints are the hand's, its open and closed targets per grasp
primitive, its contact links, the genes it adds to the genome, and what its YAML keys must be.
Nothing outside ``pipeline/sim/hands/`` knows which family a robot has.

The families import pybullet inside the methods that load a model: reading a robot YAML (and
building the command-line flags) stays free of it.
"""

from __future__ import annotations

import functools
import hashlib
import os
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from pipeline.sim.yaml_checks import Check

if TYPE_CHECKING:
    from pipeline.sim.robot_config import RobotConfig

MODEL_FORMAT = "robots-v3"  #: bump when generated model files change (v3: STL collision hulls)


class JointInfo(NamedTuple):
    """One joint of a loaded model (``getJointInfo``): the list of them is indexed by joint."""

    name: str
    type: int
    lower: float
    upper: float


@dataclass(frozen=True)
class HandParts:
    """The hand of a loaded model, as the controller drives it."""

    joints: list[int]  #: actuated hand joints, in the order of the targets
    open_targets: np.ndarray
    close_targets: list[np.ndarray]  #: one row per grasp primitive
    contact_links: frozenset[int]  #: links whose contact with the object is a touch
    gripper_links: list[int]  #: links of the hand, checked against the upper arm
    ik_link: int  #: IK target and behaviour descriptor
    #: ``changeDynamics`` settings (with their ``link``) the hand needs, applied after loading
    #: and before the arm's; ``scene.json`` lists them for the shipped replay script.
    dynamics: tuple[dict, ...] = ()


class HandFamily(ABC):
    """One family of hands; ``pipeline.sim.hands.FAMILIES`` holds one instance per ``kind``."""

    kind: str  #: the robot YAML's ``kind``
    loader: str = "loadURDF"  #: how ``scene/replay.py`` loads the model file
    fixed_base: bool = True  #: ``useFixedBase`` of that load
    primitive_genes: int = 0  #: genes the family adds after the waypoints' 18

    @abstractmethod
    def schema(self) -> tuple[dict[str, Check], dict[str, Check]]:
        """(required, optional) YAML keys of the family, with their checks."""

    @abstractmethod
    def describe(self, raw: dict) -> Any:
        """The family's typed hand description from a schema-checked YAML mapping."""

    def consistency(self, raw: dict, errors: list[str]) -> None:
        """What no single hand key can say (appended to ``errors``); nothing by default."""
        return None

    def hand_files(self, cfg: RobotConfig) -> list[Path]:
        """Model files the description names besides the arm's ``model``."""
        return []

    @abstractmethod
    def model_file(self, cfg: RobotConfig) -> Path:
        """The file pybullet loads (a generated copy in the cache)."""

    @abstractmethod
    def load_body(self, cfg: RobotConfig, client: int) -> int:
        """Load the model at the robot's base pose; its body id."""

    @abstractmethod
    def parts(self, cfg: RobotConfig, joints: list[JointInfo]) -> HandParts:
        """The hand of the loaded model whose joints are ``joints``."""

    @abstractmethod
    def model_errors(self, cfg: RobotConfig, joints: list[JointInfo]) -> list[str]:
        """Hand indices and names of the description that the model does not have."""

    def primitive(self, cfg: RobotConfig, extra_genes: np.ndarray) -> int:
        """The grasp primitive that the genes after the waypoints' pick."""
        return 0

    def extra_genes(self, cfg: RobotConfig, primitive_gene: np.ndarray | float,
                    batch_shape: tuple[int, ...]) -> np.ndarray:
        """(*batch_shape, primitive_genes) genes that encode ``primitive_gene``."""
        return np.zeros((*batch_shape, 0))


@functools.lru_cache(maxsize=1024)
def _sha256_of(path: str, size: int, mtime_ns: int) -> str:
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def file_digest(path: Path) -> str:
    """sha256 of a file's bytes ("missing" where it is not one), read again only when its
    size or modification time changed: cheap to ask at every world build."""
    try:
        stat = os.stat(path)
    except OSError:
        return "missing"
    return _sha256_of(str(path), stat.st_size, stat.st_mtime_ns)


def model_digest(*parts: str) -> str:
    """Short hash naming a generated model file after everything it is made from."""
    return hashlib.sha256("\0".join((MODEL_FORMAT, *parts)).encode()).hexdigest()[:12]


def example_robot_data_share() -> Path:
    """The robot files of the example-robot-data wheel (installed under ``cmeel.prefix``).

    Raises:
        FileNotFoundError: the wheel is installed without them.
    """
    from importlib import metadata

    share = Path(metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data"))
    if not share.is_dir():
        raise FileNotFoundError(f"example-robot-data's robot files not found at {share}")
    return share


ERD_PACKAGE = "package://example-robot-data/"  #: how example-robot-data's URDFs name its files


def model_source(cfg: RobotConfig) -> Path:
    """The model file the description's ``model`` names, as found on this machine.

    ``model`` is one of: ``package://example-robot-data/<path>`` (the example-robot-data
    wheel), an absolute path, a path relative to the robot YAML's folder (a user's own URDF
    beside its YAML), or a path inside pybullet_data (the paper's Kuka models). A name that is
    none of these resolves into pybullet_data, where ``model_files`` reports it missing.
    """
    import pybullet_data

    if cfg.model.startswith(ERD_PACKAGE):
        return example_robot_data_share() / cfg.model[len(ERD_PACKAGE):]
    path = Path(cfg.model).expanduser()
    if path.is_absolute():
        return path
    if cfg.folder is not None and (cfg.folder / path).is_file():
        return cfg.folder / path
    return Path(pybullet_data.getDataPath()) / path


def mesh_path(name: str, model: Path, share: Path | None) -> str | None:
    """The absolute path of a mesh the URDF ``model`` names, or None where it is not found.

    ``package://example-robot-data/…`` is in the wheel; another ``package://pkg/…`` is looked
    up as pybullet does (beside the URDF) and as ROS does (``pkg`` a folder above the URDF);
    a plain relative path is beside the URDF.
    """
    if name.startswith(ERD_PACKAGE):
        return None if share is None else str(share / name[len(ERD_PACKAGE):])
    if Path(name).is_absolute():
        return name
    rest = name.removeprefix("package://")
    candidates = [model.parent / rest]
    if rest != name and "/" in rest:
        package, inside = rest.split("/", 1)
        candidates += [folder / inside for folder in model.parents if folder.name == package]
    return next((str(c.resolve()) for c in candidates if c.is_file()), None)


def share_or_none() -> Path | None:
    """example-robot-data's files, or None where the wheel is not installed (a user's URDF
    does not need it)."""
    try:
        return example_robot_data_share()
    except (FileNotFoundError, ImportError):
        return None


def movable_joint_errors(key: str, indices, joints: list[JointInfo]) -> list[str]:
    """``key``'s joint indices that are not in the model, or fixed there."""
    from pipeline.sim.bullet import pb

    n, errors = len(joints), []
    for j in indices:
        if not 0 <= j < n:
            errors.append(f"{key}: joint {j} is not in the model (joints 0-{n - 1})")
        elif joints[j].type == pb.JOINT_FIXED:
            errors.append(f"{key}: joint {j} ({joints[j].name}) is fixed in the model")
    return errors


def link_errors(key: str, links, joints: list[JointInfo], lowest: int = 0) -> list[str]:
    """``key``'s link indices that are not in the model (``lowest``: -1 admits the base)."""
    n = len(joints)
    return [f"{key}: link {link} is not in the model (links {lowest}-{n - 1})"
            for link in links if not lowest <= link < n]
