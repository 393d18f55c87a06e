"""The paper's MAP-Elites variation operator as a pyribs emitter: pick parents, mutate genes.

pyribs' ``GaussianEmitter`` perturbs every gene and samples parents uniformly; the paper mutates
each gene with probability 0.3 (σ = 0.5, no crossover) and its ME variants differ only in how
they pick parents among the elites (§4.2). This is the smallest piece pyribs lacks.
"""

from __future__ import annotations

import numpy as np
from ribs.emitters import EmitterBase

from pipeline.qd.bandit import FamilyBandit
from pipeline.qd.novelty import K_NEIGHBOURS, novelty_among
from pipeline.qd.state import StateError, array, restore_rng, rng_state
from pipeline.qd.variation import Seeding, mutate, parent_sigmas

#: uniform: ME-rand · success: ME-scs · fitness: ME-fit · novelty: ME-nov ·
#: novelty_fitness: ME-nov-fit · novelty_success: ME-nov-scs
SELECTIONS = ("uniform", "success", "fitness", "novelty", "novelty_fitness", "novelty_success")
#: Rules that take every successful elite first and fill up uniformly while there are fewer
#: than λ: ME-scs, and ME-nov-scs / ME-nov-fit, whose novelty pressure applies to successes
#: only (paper §4.2 "similarly to ME-scs", §5.3; the authors' code fills with random elites
#: too, drawn without replacement, where ours draws with replacement as ME-scs does). With λ
#: successes, ME-nov-fit cuts its last Pareto front by novelty (the authors: NSGA-II crowding).
SUCCESS_FIRST = ("success", "novelty_success", "novelty_fitness")
#: What fills a success-first batch while there are fewer than λ successes: mutants of uniformly
#: drawn elites (the paper), or fresh genomes from the seeding (e.g. the object prior).
FILLS = ("elites", "fresh")
#: Which approach family each fresh genome comes from: as the prior draws them, or following
#: which families succeed in this run (``pipeline.qd.bandit``; a prior with families, fill fresh).
APPROACH_SHARES = ("prior", "bandit")


class ParentSelectionEmitter(EmitterBase):
    """Uniform random genomes until the archive holds an elite, then mutated elites.

    Args:
        archive: the method's archive (a ``GridArchive`` with a ``success`` field).
        selection: ``"uniform"`` (ME-rand: parents uniform among elites); ``"success"``
            (ME-scs: parents uniform among successful elites, filled up with uniformly drawn
            elites when there are fewer successes than ``batch_size``); ``"fitness"``
            (ME-fit: the fittest elites, ties at random); ``"novelty"`` (ME-nov: the most
            novel elites); ``"novelty_success"`` (ME-nov-scs) and ``"novelty_fitness"``
            (ME-nov-fit): as ME-scs while there are fewer successes than ``batch_size``,
            then the most novel successes, or the successes by Pareto fronts over novelty
            and fitness. The ranked rules over all elites cycle when there are fewer than
            ``batch_size``.
        sigma: standard deviation of the Gaussian mutation, e.g. ``0.5``.
        gene_probability: probability that a gene is mutated, e.g. ``0.3``.
        batch_size: λ, offspring per ``ask()``.
        initial_population: uniform random genomes asked first, e.g. ``100``.
        seed: seed of this emitter's generator.
        seeding: where fresh genomes come from (default: uniform, the paper).
        success_sigma: σ for children of successful parents; None: ``sigma`` (the paper).
        fill: ``"elites"`` or ``"fresh"``, see ``FILLS`` (success-first rules only).
        approach_shares: ``"prior"`` or ``"bandit"``, see ``APPROACH_SHARES``.
    """

    def __init__(self, archive, *, selection: str, sigma: float = 0.5,
                 gene_probability: float = 0.3, batch_size: int = 100,
                 initial_population: int = 100, seed: int | None = None,
                 seeding: Seeding = Seeding(), success_sigma: float | None = None,
                 fill: str = "elites", approach_shares: str = "prior") -> None:
        if selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {SELECTIONS}, got {selection!r}")
        if fill not in FILLS or (fill == "fresh" and selection not in SUCCESS_FIRST):
            raise ValueError(f"fill must be one of {FILLS} ('fresh' only with {SUCCESS_FIRST}), "
                             f"got {fill!r} for {selection!r}")
        if approach_shares not in APPROACH_SHARES or approach_shares == "bandit" and not (
                seeding.has_families and fill == "fresh"):
            raise ValueError(f"approach_shares must be one of {APPROACH_SHARES} ('bandit' only "
                             f"with a seeding of families and fill 'fresh'), got "
                             f"{approach_shares!r}")
        super().__init__(archive, solution_dim=archive.solution_dim,
                         bounds=[(-1.0, 1.0)] * archive.solution_dim,
                         lower_bounds=None, upper_bounds=None)
        self.selection = selection
        self.sigma = sigma
        self.gene_probability = gene_probability
        self.batch_size = batch_size
        self.initial_population = initial_population
        self.seeding, self.success_sigma, self.fill = seeding, success_sigma, fill
        self.rng = np.random.default_rng(seed)
        self.asked = 0
        self.last_parents: np.ndarray | None = None  #: archive indices of the last parents
        self.bandit = (FamilyBandit(seeding.sampler.available) if approach_shares == "bandit"
                       else None)
        self.last_fresh = 0  #: genomes the seeding drew at the end of the last batch

    def select_parents(self) -> np.ndarray:
        """Archive rows (positions in ``archive.data()``) of the next λ parents."""
        data = self.archive.data(["index", "success", "fitness", "measures"])
        n = len(data["index"])
        if self.selection == "uniform":
            return self.rng.integers(0, n, size=self.batch_size)
        if self.selection in SUCCESS_FIRST:
            successes = np.flatnonzero(data["success"])
            if len(successes) < self.batch_size:
                fill = self.rng.integers(0, n, size=self.batch_size - len(successes))
                return np.concatenate([successes, fill])
            if self.selection == "success":
                return successes[self.rng.integers(0, len(successes), size=self.batch_size)]
            return self.ranked(data, successes)[: self.batch_size]
        return np.resize(self.ranked(data, np.arange(n)), self.batch_size)

    def ranked(self, data: dict, rows: np.ndarray) -> np.ndarray:
        """``rows`` of the archive, best first under the ranked selection rule (novelty is
        measured among all elites)."""
        # A random permutation first, then a stable sort: ties (e.g. the many zero fitnesses
        # of failed grasps) are broken at random rather than by archive position.
        order = rows[self.rng.permutation(len(rows))]
        fitness = np.asarray(data["fitness"])[order]
        if self.selection == "fitness":
            return order[np.argsort(-fitness, kind="stable")]
        novelty = novelty_among(np.asarray(data["measures"]), K_NEIGHBOURS)[order]
        if self.selection == "novelty_fitness":
            return order[pareto_order(novelty, fitness, self.batch_size)]
        return order[np.argsort(-novelty, kind="stable")]

    def ask(self) -> np.ndarray:
        """λ mutated parents, or uniform genomes while the archive is empty or the initial
        population is not all asked."""
        if self.asked < self.initial_population or self.archive.empty:
            first = self.asked == 0
            n = self.initial_population if first else self.batch_size
            self.asked += n
            self.last_parents = None
            if first:  # drawn in the prior's own shares: nothing is known of the families yet
                given = 0 if self.seeding.initial is None else min(len(self.seeding.initial), n)
                self.last_fresh = n - given
                return self.seeding.initial_population(self.rng, n, self.solution_dim)
            return self._fresh(n)
        successes = np.flatnonzero(self.archive.data("success"))
        if self.fill == "fresh" and len(successes) < self.batch_size:
            rows = successes  # mutants of every success, then fresh genomes
        else:
            rows = self.select_parents()
        data = self.archive.data(["solution", "success"])
        self.last_parents = rows
        children = mutate(data["solution"][rows], self.rng,
                          parent_sigmas(data["success"][rows], self.sigma, self.success_sigma),
                          self.gene_probability)
        self.last_fresh = 0
        if len(rows) < self.batch_size:
            children = np.concatenate([children, self._fresh(self.batch_size - len(rows))])
        self.asked += len(children)
        return children

    def _fresh(self, n: int) -> np.ndarray:
        """``n`` genomes of the seeding, of the families the bandit chooses (if any)."""
        families = None if self.bandit is None else self.bandit.choose(self.rng, n)
        self.last_fresh = n
        return self.seeding.draw(self.rng, n, self.solution_dim, families)

    def learn(self, genomes: np.ndarray, success: np.ndarray) -> None:
        """Tell the bandit (if any) how the last batch's fresh genomes did: the whole batch as
        asked, ``success`` per genome."""
        if self.bandit is not None and self.last_fresh:
            fresh = slice(len(genomes) - self.last_fresh, None)
            self.bandit.update(self.seeding.sampler.families(genomes[fresh]), success[fresh])
        self.last_fresh = 0

    def state_dict(self) -> dict:
        """The emitter's generator, counter and last parents, as plain data."""
        state = {"rng": rng_state(self.rng), "asked": self.asked,
                 "last_parents": self.last_parents}
        if self.bandit is not None:  # a search without one writes what it always wrote
            state["bandit"] = {**self.bandit.state_dict(), "last_fresh": self.last_fresh}
        return state

    def load_state_dict(self, state: dict) -> None:
        """Continue from ``state_dict()``'s data.

        Raises:
            StateError: a malformed state.
        """
        self.rng = restore_rng(state["rng"])
        self.asked = int(state["asked"])
        parents = state["last_parents"]
        self.last_parents = None if parents is None else array(parents, shape=(-1,),
                                                               name="last_parents")
        if self.bandit is not None:
            if not isinstance(state.get("bandit"), dict):
                raise StateError("emitter state: no bandit counts")
            self.bandit.load_state_dict(state["bandit"])
            self.last_fresh = int(state["bandit"]["last_fresh"])


def pareto_order(a: np.ndarray, b: np.ndarray, needed: int) -> np.ndarray:
    """Rows by non-dominated front over two higher-is-better scores, first fronts first.

    Only as many fronts as hold ``needed`` rows are peeled; the rest follow in input order.
    (pyribs' NSLC ranker does the same with a quadratic pure-Python sort, far too slow for
    an archive of thousands of elites; in two dimensions a front is one sorted sweep.)
    """
    remaining = np.arange(len(a))
    ranked: list[np.ndarray] = []
    count = 0
    while count < needed and len(remaining):
        sweep = remaining[np.lexsort((-b[remaining], -a[remaining]))]
        # Sweep by a descending (ties: b descending). Everything before a row has at least
        # its a, so the row is dominated when an earlier b is larger, or equal with a larger
        # a: compare with the first row that reached the running best b (equal pairs never
        # dominate each other).
        sa, sb = a[sweep], b[sweep]
        best_before = np.concatenate([[-np.inf], np.maximum.accumulate(sb)[:-1]])
        new_best = sb > best_before
        first_at_best = np.maximum.accumulate(np.where(new_best, np.arange(len(sweep)), 0))
        on_front = new_best | ((sb == best_before) & (sa[first_at_best] == sa))
        front = sweep[on_front]
        ranked.append(front)
        count += len(front)
        remaining = np.setdiff1d(remaining, front, assume_unique=True)
    ranked.append(remaining)
    return np.concatenate(ranked)
