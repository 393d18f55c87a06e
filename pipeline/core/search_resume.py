"""Which state a generate run goes on from: an interrupted run's checkpoint (resume), a finished
run's (``--extend``), or none (start over); and the refusals when a checkpoint belongs to another
config. The checkpoint files themselves are ``pipeline.qd.generation``'s.

A checkpoint is keyed by the search's settings without the robot's content hash (the digest
older checkpoints were keyed by); the robot's hash and the object's travel in its ``upstream``,
so an edited robot or mesh starts the search over instead of resuming it.
"""

from __future__ import annotations

from pathlib import Path

from pipeline.core import compat
from pipeline.core.runner import config_hash
from pipeline.qd.generation import (
    Checkpoint,
    GenerationState,
    extend,
    load_checkpoint,
    remove_checkpoints,
)
from pipeline.util.errors import UserError


def search_settings(settings: dict) -> dict:
    """Settings without the robot's content hash: what a checkpoint of the search is keyed by."""
    return {k: v for k, v in settings.items() if k != "robot_sha256"}


def checkpoint_digest(settings: dict) -> str:
    """What checkpoints are keyed by (a search of default options keeps its older key)."""
    return config_hash(compat.generate_checkpoint_key(search_settings(settings)))


def may_extend(previous: dict, current: dict, budget: int, extending: bool,
               folder: Path) -> bool:
    """Whether the finished run of settings ``previous`` may be continued under ``current``
    (only the budget grew, and ``--extend`` with the finished run's checkpoint).

    Raises:
        UserError: the budget grew without --extend, or the finished run's checkpoint is gone.
    """
    previous, current = search_settings(previous), search_settings(current)
    old_budget = previous.get("budget", 0)
    if {**previous, "budget": current["budget"]} != current or old_budget >= budget:
        return False
    if not extending:
        raise finished_run(folder, old_budget, budget)
    saved = load_checkpoint(folder)
    if (saved is None or saved.evaluations != old_budget
            or saved.config_hash != checkpoint_digest(previous)):
        raise UserError(f"{folder} has no checkpoint of its finished run to extend (missing "
                        f"or from an older format); pass --force generate to start over")
    return True


def starting_state(folder: Path, fresh: GenerationState, ours: dict, budget: int,
                   extending: bool, forced: bool, upstreams: tuple[str, str | None],
                   log) -> GenerationState:
    """The state to go on from under the settings ``ours``: restored from the checkpoint in
    ``folder`` when it is this config's (or a finished run's it extends), else ``fresh``.
    ``upstreams``: (today's upstream hash, the upstream stages' hash alone).

    Raises:
        UserError: a pickled, damaged or foreign checkpoint (--force generate removes it), or
            one of another config.
    """
    upstream, stages_hash = upstreams
    saved = None
    if forced:  # --force generate searches again, whatever is there
        remove_checkpoints(folder)
    else:
        saved = load_checkpoint(folder)
    if saved is not None and not saved.current(fresh.method):
        log("generate: the checkpoint was written by an older version of the search code; "
            "starting over")
        saved = None
    accepted = (None, upstream, *compat.checkpoint_upstreams(stages_hash))
    if saved is not None and saved.upstream not in accepted:
        log("generate: the object or the robot changed since the checkpoint was written; "
            "starting over")
        saved = None
    state = fresh if saved is None else _resumable(saved, fresh, ours, budget, extending,
                                                   folder, log)
    state.budget = budget  # lets a later rerun name the budget it was heading for
    state.upstream = upstream
    return state


def _resumable(saved: Checkpoint, fresh: GenerationState, ours: dict, budget: int,
               extending: bool, folder: Path, log) -> GenerationState:
    """``fresh`` restored from ``saved`` if this config may go on from it (resume, or --extend
    a finished run).

    Raises:
        UserError: it is another config's, or a finished run that needs --extend.
    """
    digest = checkpoint_digest(ours)
    if saved.config_hash == digest:
        state = saved.restore(fresh)
        if state.evaluations > 0:
            log(f"generate: resuming at {state.evaluations}/{budget} evaluations")
        return state
    # A finished run of budget B holds exactly B evaluations, which identifies its config.
    finished = saved.config_hash == checkpoint_digest({**ours, "budget": saved.evaluations})
    if finished and saved.evaluations < budget:
        if not extending:
            raise finished_run(folder, saved.evaluations, budget)
        log(f"generate: extending the finished {saved.evaluations}-evaluation run to "
            f"{budget}" + {True: " (its last generation was cut short, so the result will "
                                 "differ from a run started with this budget)",
                           None: " (an older checkpoint: whether the result equals a run "
                                 "started with this budget is unknown)",
                           False: ""}[saved.truncated])
        state = saved.restore(fresh)
        extend(state, digest)
        return state
    heading_for = saved.budget
    if heading_for is not None and saved.config_hash == checkpoint_digest(
            {**ours, "budget": heading_for}):
        raise UserError(f"{folder} holds an unfinished run of this config to --budget "
                        f"{heading_for} ({saved.evaluations} evaluations done); rerun with "
                        f"--budget {heading_for} to finish it, or pass --force generate to "
                        f"discard it")
    raise UserError(f"{folder} holds an unfinished run with another config; pass --force "
                    f"generate to discard it or choose another --run-dir")


def finished_run(folder: Path, done: int, budget: int) -> UserError:
    return UserError(f"{folder} holds a finished {done}-evaluation run of this config; pass "
                     f"--extend to continue it to {budget}, --force generate to replace it, "
                     f"or choose another --run-dir")
