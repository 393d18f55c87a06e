"""SERENE (Paolo et al. 2021) as the paper's authors ran it on grasping.

The budget is cut into chunks of 1,000 evaluations. Exploration and exploitation alternate:

- **Exploration**: Novelty Search (``PopulationSearch``; 5 random children per generation join
  the novelty archive). Every rewarded individual (fitness > 0) it finds becomes a *candidate
  emitter*, and its descriptor joins the reward archive.
- **Exploitation**, only when candidates or emitters exist. First the candidates, most novel
  against the reward archive first, are tried while more than a third of the chunk is left: 6
  mutants of the rewarded genome, then 5 generations. A candidate whose population improved
  (mean fitness of its last 3 generations above its first 3) becomes an emitter; the others are
  dropped. Then emitters run one at a time until the chunk is spent or the running one
  stagnates. Each is drawn at random from the Pareto front of novelty (of its rewarded genome,
  against the reward archive) and improvement.

An emitter is the authors' "fitness emitter", an elitist (6 + 12) evolution strategy. It
mutates every gene by N(0, σ²), σ being a third of the distance from the rewarded genome to its
nearest neighbour in the NS population and offspring. Emitter members more novel than the
emitter's best so far are kept as archive candidates; when an emitter stops, 5 random ones join
the novelty archive.

The paper gives only the chunk (1,000), the emitter population (6) and the additions (5); the
rest follows the authors' code (their SERENE for grasping, with the "custom" stagnation test).
On grasping most candidates show no improvement in 5 generations, so the method mostly falls
back to NS (paper §5.2). Exploitation asks for 6 or 12 genomes at a time, so it keeps at most
12 workers busy.
"""

from __future__ import annotations

import numpy as np

from pipeline.qd.base import Method, batch_state, load_batch
from pipeline.qd.novelty import K_NEIGHBOURS, novelty_against, with_sentinel
from pipeline.qd.population import PopulationSearch
from pipeline.qd.results import Batch
from pipeline.qd.serene_emitter import FitnessEmitter
from pipeline.qd.state import StateError, array, restore_rng, rng_state
from pipeline.qd.variation import Seeding

CHUNK = 1000
EMITTER_ADDITIONS = 5  #: archive candidates of a finished emitter that join the novelty archive
EXPLORER_ADDITIONS = 5  #: random children of each NS generation added (official SERENE code)
CANDIDATE_GENERATIONS = 5  #: generations a candidate emitter gets to show an improvement
SIGMA_DIVISOR = 3  #: σ = nearest-neighbour distance / 3 (three standard deviations)


class Serene(Method):
    """Alternating NS exploration and emitter exploitation chunks (see the module doc);
    ``seeding`` and ``success_sigma`` go to the NS explorer (``PopulationSearch``)."""

    #: 2: the authors' candidate trial, fitness emitters and one-at-a-time emitter runs
    #: (1 ran every candidate as a CMA-ES emitter, side by side)
    STATE_VERSION = 2

    def __init__(self, name: str, genome_size: int, seed: int, *, population_size: int = 100,
                 sigma: float = 0.5, gene_probability: float = 0.3,
                 k_neighbors: int = K_NEIGHBOURS, chunk: int = CHUNK,
                 seeding: Seeding = Seeding(), success_sigma: float | None = None) -> None:
        super().__init__(name)
        self.genome_size = genome_size
        self.chunk = chunk
        self.sigma = sigma
        self.k_neighbors = k_neighbors
        self.explorer = PopulationSearch("ns", "novelty", genome_size, seed,
                                         population_size=population_size, sigma=sigma,
                                         gene_probability=gene_probability,
                                         k_neighbors=k_neighbors,
                                         archive_additions=EXPLORER_ADDITIONS,
                                         archive_rule="random", seeding=seeding,
                                         success_sigma=success_sigma)
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        self.phase = "explore"
        self.explored = 0  #: evaluations of the current exploration chunk
        self.budget_left = 0  #: evaluations left in the current exploitation chunk
        self.candidates: list[FitnessEmitter] = []
        self.trying: FitnessEmitter | None = None  #: the candidate being tried
        self.emitters: list[FitnessEmitter] = []
        self.running: FitnessEmitter | None = None  #: the emitter being run
        self.finished: list[FitnessEmitter] = []  #: stopped this chunk, archive candidates pending
        self.rewarded = np.zeros((0, 3))  #: the reward archive's behaviours
        self.flagged: set[bytes] = set()  #: rewarded genomes already made candidates
        self.offspring: Batch | None = None  #: NS's last children
        self.reference = np.zeros((0, 3))  #: behaviours emitter novelty is measured against
        self.phases: list[str] = []  #: the phase of every ask, for inspection

    # -- ask/tell --------------------------------------------------------------------------

    def _ask(self) -> np.ndarray:
        self.phases.append(self.phase)
        if self.phase == "explore":
            return self.explorer.ask()
        return (self.trying or self.running).ask(self.rng)

    def _tell(self, batch: Batch) -> None:
        if self.phase == "explore":
            self._tell_explorer(batch)
        elif len(batch) == self.asked:  # else the budget cut it short: nothing follows
            self.budget_left -= len(batch)
            if self.trying is not None:
                self._tell_candidate(batch)
            else:
                self._tell_running(batch)

    # -- exploration -----------------------------------------------------------------------

    def _tell_explorer(self, batch: Batch) -> None:
        if self.explorer.population is not None:  # the authors look at parents + children
            self._collect_candidates(self.explorer.population.concat(batch))
        self.explorer.tell(batch)
        self.offspring = batch
        self.explored += len(batch)
        if self.explored >= self.chunk:
            self.explored = 0
            if self.candidates or self.emitters:
                self._start_exploitation()

    def _collect_candidates(self, pool: Batch) -> None:
        for i in np.flatnonzero(pool.fitness > 0):
            key = pool.genomes[i].tobytes()
            if key in self.flagged:
                continue
            self.flagged.add(key)
            others = np.delete(pool.genomes, i, axis=0)
            nearest = np.linalg.norm(others - pool.genomes[i], axis=1).min()
            sigma = nearest / SIGMA_DIVISOR if nearest > 0 else self.sigma
            descriptor = with_sentinel(pool.descriptors[i:i + 1], pool.eligible[i:i + 1])
            self.candidates.append(FitnessEmitter(pool.genomes[i], descriptor[0], float(sigma)))
            self.rewarded = np.vstack([self.rewarded, descriptor])

    # -- exploitation ----------------------------------------------------------------------

    def _start_exploitation(self) -> None:
        self.phase, self.budget_left = "exploit", self.chunk
        if self.candidates:  # most novel against the reward archive first (stable)
            novelty = novelty_against([c.descriptor for c in self.candidates], self.rewarded,
                                      self.k_neighbors)
            self.candidates = [self.candidates[i]
                               for i in np.argsort(-novelty, kind="stable")]
        self._next_candidate()

    def _next_candidate(self) -> None:
        if self.candidates and self.budget_left > self.chunk / 3:
            self.trying = self.candidates.pop(0)
            return
        self.trying = None
        self.reference = np.vstack([
            with_sentinel(self.explorer.population.descriptors,
                          self.explorer.population.eligible),
            with_sentinel(self.offspring.descriptors, self.offspring.eligible),
            self.explorer.archive.data("measures").reshape(-1, 3), self.rewarded])
        self._next_emitter()

    def _tell_candidate(self, batch: Batch) -> None:
        candidate = self.trying
        candidate.tell(batch)
        if candidate.steps == CANDIDATE_GENERATIONS:
            candidate.estimate_improvement()
            if candidate.improvement > 0:
                self.emitters.append(candidate)
            self._next_candidate()

    def _next_emitter(self) -> None:
        if not self.emitters or self.budget_left <= 0:
            self._end_exploitation()
            return
        novelty = novelty_against([e.descriptor for e in self.emitters], self.rewarded,
                                  self.k_neighbors)
        improvement = np.array([e.improvement for e in self.emitters])
        self.running = self.emitters[self.rng.choice(_first_front(novelty, improvement))]
        if not self.running.beaten:  # the ancestor is its most novel member: as of now
            self.running.most_novel = float(
                novelty_against(self.running.descriptor, self.reference, self.k_neighbors)[0])

    def _tell_running(self, batch: Batch) -> None:
        emitter = self.running
        emitter.tell(batch)
        members = emitter.population
        novelty = novelty_against(with_sentinel(members.descriptors, members.eligible),
                                  self.reference, self.k_neighbors)
        more_novel = np.flatnonzero(novelty > emitter.most_novel)
        if len(more_novel):
            found = members.take(more_novel)
            emitter.archive_candidates = (found if emitter.archive_candidates is None
                                          else emitter.archive_candidates.concat(found))
            emitter.most_novel, emitter.beaten = float(novelty.max()), True
        if emitter.stagnated(self.genome_size):
            self.emitters.remove(emitter)
            self.finished.append(emitter)
            self.rewarded = np.vstack([self.rewarded, emitter.descriptor])
            self.running = None
            self._next_emitter()
        elif self.budget_left <= 0:
            emitter.estimate_improvement()
            self._end_exploitation()

    def _end_exploitation(self) -> None:
        for emitter in self.finished:
            found = emitter.archive_candidates
            if found is not None:
                rows = self.rng.permutation(len(found))[:EMITTER_ADDITIONS]
                self.explorer.add_to_archive(found, np.sort(rows))
        self.finished, self.running, self.trying = [], None, None
        self.phase = "explore"


    # -- state -----------------------------------------------------------------------------

    def _state(self) -> dict:
        pool = _emitter_pool([*self.candidates, self.trying, *self.emitters, self.running,
                              *self.finished])
        rows = {id(e): k for k, e in enumerate(pool)}
        ref = (lambda e: None if e is None else rows[id(e)])  # noqa: E731
        return {"explorer": self.explorer.state_dict(), "rng": rng_state(self.rng),
                "phase": self.phase, "explored": self.explored, "budget_left": self.budget_left,
                "pool": [e.state_dict() for e in pool],
                "candidates": [ref(e) for e in self.candidates], "trying": ref(self.trying),
                "emitters": [ref(e) for e in self.emitters], "running": ref(self.running),
                "finished": [ref(e) for e in self.finished], "rewarded": self.rewarded,
                "flagged": _keys_array(self.flagged), "offspring": batch_state(self.offspring),
                "reference": self.reference, "phases": list(self.phases)}

    def _load_state(self, state: dict) -> None:
        if state["phase"] not in ("explore", "exploit"):
            raise StateError(f"bad SERENE phase {state['phase']!r}")
        self.explorer.load_state_dict(state["explorer"])
        self.rng = restore_rng(state["rng"])
        self.phase, self.explored = state["phase"], int(state["explored"])
        self.budget_left = state["budget_left"]
        pool = [FitnessEmitter.from_state(e) for e in state["pool"]]
        ref = (lambda k: None if k is None else pool[k])  # noqa: E731
        self.candidates = [ref(k) for k in state["candidates"]]
        self.trying, self.running = ref(state["trying"]), ref(state["running"])
        self.emitters = [ref(k) for k in state["emitters"]]
        self.finished = [ref(k) for k in state["finished"]]
        self.rewarded = array(state["rewarded"], shape=(-1, 3), name="rewarded")
        self.flagged = {row.tobytes() for row in array(state["flagged"], dtype=np.uint8,
                                                       shape=(-1, -1), name="flagged")}
        self.offspring = load_batch(state["offspring"])
        self.reference = array(state["reference"], shape=(-1, 3), name="reference")
        self.phases = [str(p) for p in state["phases"]]


def _first_front(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows no other row dominates on two higher-is-better scores."""
    at_least = (a[None, :] >= a[:, None]) & (b[None, :] >= b[:, None])
    better = (a[None, :] > a[:, None]) | (b[None, :] > b[:, None])
    return np.flatnonzero(~(at_least & better).any(axis=1))


def _emitter_pool(emitters: list) -> list[FitnessEmitter]:
    """The distinct emitters among ``emitters`` (None left out), first occurrence first."""
    seen: dict[int, FitnessEmitter] = {}
    for e in emitters:
        if e is not None:
            seen.setdefault(id(e), e)
    return list(seen.values())


def _keys_array(keys: set[bytes]) -> np.ndarray:
    """Equal-length byte strings as the rows of a uint8 array, sorted."""
    ordered = sorted(keys)
    width = len(ordered[0]) if ordered else 0
    if any(len(k) != width for k in ordered):
        raise ValueError("flagged genomes of different lengths")
    return np.frombuffer(b"".join(ordered), dtype=np.uint8).reshape(len(ordered), width)
