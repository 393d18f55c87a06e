"""Stage runner: one stage, one folder of the run directory, one manifest written last.

``<run-dir>/<stage>/manifest.json`` records the stage's config, the hashes of its inputs,
provenance (code and package versions) and timings. A stage whose manifest matches the current
config is skipped; ``force`` (``--force STAGE`` on the command line) reruns it. A stage whose
inputs alone changed (an upstream stage reran) reruns; any other change is refused unless the
stage can continue the old run (``generate --extend``). The runner knows stages only through
``pipeline.core.stage.Stage``; which stages exist is the command line's business.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pipeline.core import compat
from pipeline.core.rundir import RunDir
from pipeline.core.stage import Stage, StageContext
from pipeline.util.atomic import write_json
from pipeline.util.errors import UserError
from pipeline.util.provenance import provenance

# Config keys that hash a stage's input files, not user choices.
INPUT_SUFFIX = "_sha256"
UPSTREAM = "upstream_sha256"  #: added to every stage's config: its required stages' configs


def config_hash(config: dict) -> str:
    """sha256 of ``config`` as sorted JSON: what manifests and checkpoints are keyed by."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def read_manifest(run: RunDir | Path, name: str) -> dict | None:
    """The stage's manifest, or None when it has not finished there.

    Raises:
        UserError: the manifest is damaged (names the file and ``--force``).
    """
    path = _run(run).stage(name).manifest
    if not path.exists():
        return None
    try:
        manifest = json.loads(path.read_text())
        if not isinstance(manifest, dict) or not isinstance(manifest.get("config"), dict):
            raise ValueError("not a manifest")
    except (OSError, ValueError):
        raise UserError(f"{path} is damaged; pass --force {name} to redo the {name} "
                        f"stage") from None
    return manifest


def _run(run: RunDir | Path) -> RunDir:
    return run if isinstance(run, RunDir) else RunDir(run)


def recorded_settings(stage: Stage, config: Any, context: StageContext) -> dict:
    """The settings the manifest records: the stage's, plus its upstream stages' hash, as JSON
    stores them (tuples become lists), so they compare equal to a reloaded manifest."""
    own = stage.settings(config, context.run)
    if stage.requires:
        own = {**own, UPSTREAM: upstream_sha256(context.run, stage.requires, context.stages)}
    return json.loads(json.dumps(own, sort_keys=True, default=str))


def run_stage(stage: Stage, config: Any, context: StageContext) -> dict:
    """Run ``stage`` unless its outputs are current; returns its manifest.

    Raises:
        UserError: the folder holds a run of other settings that cannot be continued.
    """
    settings = recorded_settings(stage, config, context)
    folder = stage.folder(context.run)
    # A forced stage does not read its old manifest, so --force gets past a damaged one.
    previous = None if context.forced(stage.name) else read_manifest(context.run, stage.name)
    if previous is not None:
        then = stage.normalize(previous.get("config", {}))
        changed, missing = _differences(stage, config, context, previous, settings)
        log = context.log
        if not changed and not missing:
            log(f"{stage.name}: up to date ({folder.path}), skipped")
            return previous
        if not changed:
            # Deleted by hand (a dataset, the asset cache): make them again. generate rebuilds
            # its files from its checkpoint without searching again.
            log(f"{stage.name}: {missing[0]}"
                + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
                + ", rerunning")
        elif all(key.endswith(INPUT_SUFFIX) for key in changed):
            # Only an input changed (an upstream stage reran): these outputs are stale.
            log(f"{stage.name}: its inputs changed ({', '.join(changed)}), rerunning")
        elif (any(key.endswith(INPUT_SUFFIX) for key in changed)
              or not stage.continues(stage_config(then), stage_config(settings), config,
                                     context)):
            was = describe_changes(changed, then, settings)
            article = "an" if stage.name[0] in "aeiou" else "a"
            raise UserError(f"{folder.path} holds {article} {stage.name} run with another "
                            f"config ({was}); repeat the flags it ran with, pass --force "
                            f"{stage.name} to replace it, or choose another --run-dir")
    folder.path.mkdir(parents=True, exist_ok=True)
    folder.manifest.unlink(missing_ok=True)  # outputs are about to change
    # A kill -9 during an atomic write (pipeline.util.atomic) leaves its hidden temporary
    # file; the run folder is locked, so no writer of ours still owns one.
    for stale in folder.path.glob(".*.tmp"):
        stale.unlink(missing_ok=True)
    started = time.time()
    outputs = stage.run(config, context)
    manifest = {"stage": stage.name, "config": settings, "config_hash": config_hash(settings),
                "outputs": outputs, "started": started,
                "wall_seconds": round(time.time() - started, 3), **provenance()}
    write_json(folder.manifest, manifest)
    return manifest


def is_current(stage: Stage, config: Any, context: StageContext) -> bool:
    """Whether ``run_stage`` would skip the stage: not forced, its manifest's settings match and
    its outputs are there (what ``sweep`` asks of every stage before it launches an object)."""
    if context.forced(stage.name):
        return False
    try:
        previous = read_manifest(context.run, stage.name)
    except UserError:  # damaged: running it says so
        return False
    if previous is None:
        return False
    settings = recorded_settings(stage, config, context)
    return _differences(stage, config, context, previous, settings) == ([], [])


def _differences(stage: Stage, config: Any, context: StageContext, previous: dict,
                 settings: dict) -> tuple[list[str], list[str]]:
    """The settings that changed since ``previous`` and why its outputs cannot be reused."""
    then = stage.normalize(previous.get("config", {}))
    return _changed(then, settings), list(stage.stale(config, context.run))


def describe_changes(keys: list[str], previous: dict, config: dict) -> str:
    """The changed ``keys``, old → new: 'budget: 20000 → 5000; params.batch_size: 10 → 100'
    (an input hash only by name)."""
    def short(value) -> str:
        text = json.dumps(value, sort_keys=True, default=str)
        return text if len(text) <= 60 else text[:57] + "..."
    parts = []
    for k in keys:
        old, new = previous.get(k), config.get(k)
        if k.endswith(INPUT_SUFFIX):
            parts.append(f"{k} changed")
        elif isinstance(old, dict) and isinstance(new, dict):  # e.g. a method's params
            parts += [f"{k}.{sub}: {short(old.get(sub))} → {short(new.get(sub))}"
                      for sub in sorted(old.keys() | new.keys()) if old.get(sub) != new.get(sub)]
        else:
            parts.append(f"{k}: {short(old)} → {short(new)}")
    return "; ".join(parts)


def upstream_sha256(run: RunDir | Path, names: tuple[str, ...],
                    stages: Mapping[str, Stage] | None = None) -> str | None:
    """Hash of what the named stages made; None when one has not run.

    A stage is represented by its ``identity(run)`` when it has one (ingest: the asset's
    contents, so that rebuilding a deleted cache or adding a config key changes nothing),
    otherwise by its config hash.
    """
    run, hashes = _run(run), {}
    for name in names:
        manifest = read_manifest(run, name)
        if manifest is None:
            return None
        stage = (stages or {}).get(name)
        identity = None if stage is None else stage.identity(run)
        hashes[name] = identity if identity is not None else manifest["config_hash"]
    return config_hash(hashes)


def stage_config(config: dict) -> dict:
    """A manifest's config as the stage's ``config(args)`` gave it (without what we added)."""
    return {k: v for k, v in config.items() if k != UPSTREAM}


def _changed(previous: dict, config: dict) -> list[str]:
    missing = object()  # a key that is absent differs from one that is None
    return sorted(k for k in config.keys() | previous.keys()
                  if previous.get(k, missing) != config.get(k, missing)
                  and not compat.unrecorded_input(k, previous, INPUT_SUFFIX))
