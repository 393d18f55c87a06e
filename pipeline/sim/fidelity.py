"""How faithfully a search evaluation simulates: the paper's physics, or a cheaper screen.

Search may screen genomes at reduced fidelity (``fast``); everything that ships is replayed and
validated at full fidelity (``full``) by the replay stage, whatever the search used, so a
dataset never holds a low-fidelity artefact. ``benchmarks/throughput.py`` measures what the
cheaper screen costs in false negatives and in grasps that fail to validate.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

#: pybullet's default number of constraint-solver iterations per simulation step (the paper's
#: and the reference code's setting: neither changes it).
FULL_SOLVER_ITERATIONS = 50
STOPPING = ("exact", "outcome", "never")  #: the early-stop modes of ``pipeline.sim.stopping``
#: What closes the hand in ``pipeline.sim.evaluation``'s rollouts: ``touch``, the palmar reflex
#: alone (the paper: a rollout that never touches never closes); ``waypoint``, the reflex or,
#: untouched, the plan reaching waypoint 2 (the hand closes there and the arm holds as after a
#: touch). A gripper whose open fingers straddle a low object without touching it (the WSG50's
#: V over a banana) can grasp it only so (``benchmarks/grasp_prior.py`` measures both). Here,
#: with the other evaluation modes, so that the flags are built without importing pybullet.
CLOSINGS = ("touch", "waypoint")


@dataclass(frozen=True)
class Fidelity:
    """Simulation settings of one evaluation; ``Fidelity()`` is the paper's."""

    name: str = "full"
    solver_iterations: int = FULL_SOLVER_ITERATIONS
    #: early stops of search evaluations (``pipeline.sim.stopping``): ``exact`` changes no
    #: result; ``outcome`` judges a touched rollout's validity only up to where success became
    #: impossible
    stopping: str = "exact"

    def __post_init__(self) -> None:
        if self.solver_iterations < 1:
            raise ValueError(f"solver_iterations must be ≥ 1, got {self.solver_iterations}")
        if self.stopping not in STOPPING:
            raise ValueError(f"stopping must be one of {STOPPING}, got {self.stopping!r}")

    def to_dict(self) -> dict:
        return asdict(self)


FULL = Fidelity()
#: full: the paper's physics, stops that change no result; outcome: the paper's physics, but a
#: touched rollout ends once success is impossible (validity judged up to there); fast: that,
#: with 20 solver iterations.
FIDELITIES = {"full": FULL, "outcome": Fidelity("outcome", stopping="outcome"),
              "fast": Fidelity("fast", solver_iterations=20, stopping="outcome")}


def fidelity(name: str) -> Fidelity:
    """The named fidelity.

    Raises:
        ValueError: an unknown name.
    """
    if name not in FIDELITIES:
        raise ValueError(f"fidelity must be one of {', '.join(FIDELITIES)}, got {name!r}")
    return FIDELITIES[name]
