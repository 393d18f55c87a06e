"""Pinches for a multi-finger hand: the object prior with a second layout, where two fingertips
meet in front of the palm, next to its palm layout.

Measured on the Allegro (``benchmarks/results/README.md``, "Pinch centres"): its index and thumb
tips meet about 9 cm in front of the palm, 5 cm beyond the palm layout's ``grasp_centre``; with
that point on the object, the primitive fixed to index-thumb and the untouched hand closed early
(``waypoint_close_step``), 4.5 % of genomes grasped small tuning objects against 2.0 % with the
palm layout, while the mug fell from 16 to 8 of 100 and the drill from 9 to 1. So a search needs
both, and each genome's layout is one of two approach families, read off its primitive gene (the
pinch primitive or not) so that any genome, drawn or mutated, has one: with
``--approach-shares bandit`` (``pipeline.qd.bandit``) the shares follow what succeeds on the
object; otherwise ``pinch_share`` of the fresh genomes are pinches.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pipeline.seeding.approach import ApproachParams, approach_params
from pipeline.seeding.priors import ObjectPrior, object_prior
from pipeline.sim.controller import WAYPOINT_GENES
from pipeline.sim.robot_config import RobotConfig
from pipeline.util.errors import UserError

LAYOUT_NAMES = ("palm", "pinch")


def primitive_count(cfg: RobotConfig) -> int:
    """How many grasp primitives the robot's primitive gene picks among (0: no such gene)."""
    return len(getattr(cfg.hand, "primitives", ()) or ())


class PinchPrior:
    """``prior(rng, n, families=None)``: genomes of the palm layout (``palm``, any primitive but
    the pinch's) or the pinch layout (``pinch``, the pinch's primitive), family i for genome i.

    Args:
        palm: the object prior in the robot's own layout.
        pinch: the same prior with the pinch centre as its grasp centre.
        params: the layout (``pinch_primitive``, ``pinch_share``).
    """

    family_names = LAYOUT_NAMES
    available = np.ones(len(LAYOUT_NAMES), bool)

    def __init__(self, palm: ObjectPrior, pinch: ObjectPrior, params: ApproachParams) -> None:
        self.palm, self.pinch, self.params = palm, pinch, params
        self.primitives = primitive_count(palm.cfg)

    def families(self, genomes: np.ndarray) -> np.ndarray:
        """(n,) 1 for each genome whose primitive gene picks the pinch primitive, else 0."""
        cfg, pinch = self.palm.cfg, self.params.pinch_primitive
        # The hand family reads the gene, as decode does.
        return np.array([cfg.family.primitive(cfg, g[WAYPOINT_GENES:]) == pinch
                         for g in np.clip(np.asarray(genomes, float), -1.0, 1.0)], dtype=int)

    def __call__(self, rng: np.random.Generator, n: int,
                 families: np.ndarray | None = None) -> np.ndarray:
        if families is None:
            families = (rng.random(n) < self.params.pinch_share).astype(int)
        families = np.asarray(families, int)
        genomes = np.empty((n, self.palm.cfg.genome_size))
        pinch, palm = np.flatnonzero(families == 1), np.flatnonzero(families != 1)
        p, k = self.params.pinch_primitive, self.primitives
        if len(pinch):
            genomes[pinch] = self.pinch(rng, len(pinch))
            genomes[pinch, WAYPOINT_GENES] = -1.0 + (2 * p + 1) / k  # the middle of its slot
        if len(palm):
            genomes[palm] = self.palm(rng, len(palm))
            slots = rng.choice([s for s in range(k) if s != p], size=len(palm))
            genomes[palm, WAYPOINT_GENES] = -1.0 + 2.0 * (slots + rng.random(len(palm))) / k
        return genomes


def object_sampler(manifest: dict, cfg: RobotConfig) -> ObjectPrior | PinchPrior:
    """The object prior of ``cfg`` on ``manifest``: with pinches where its ``prior:`` block gives
    a ``pinch_centre``, else ``pipeline.seeding.priors.object_prior`` itself.

    Raises:
        UserError: the robot has no grasp primitive to pinch with, or the object prior cannot
            be built (see ``object_prior``).
    """
    params = approach_params(cfg)
    if params.pinch_centre is None:
        return object_prior(manifest, cfg, params)
    k = primitive_count(cfg)
    if not 0 <= params.pinch_primitive < k or k < 2:
        raise UserError(f"robot {cfg.name}: prior: pinch_primitive must pick one of its "
                        f"{k} grasp primitives (and it needs at least two), got "
                        f"{params.pinch_primitive}")
    pinch_cfg = replace(cfg, grasp_centre=tuple(float(x) for x in params.pinch_centre))
    return PinchPrior(object_prior(manifest, cfg, params),
                      object_prior(manifest, pinch_cfg, params), params)
