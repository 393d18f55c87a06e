"""Stage runner: one stage, one folder of the run directory, one manifest written last.

``<run-dir>/<stage>/manifest.json`` records the stage's config, the hashes of its inputs,
provenance (code and package versions) and timings. A stage whose manifest matches the current
config is skipped; ``force`` (``--force STAGE`` on the command line) reruns it. A stage whose
inputs alone changed (an upstream stage reran) reruns; any other change is refused unless the
stage can continue the old run (``generate --extend``). Only the CLI and this module know the
stages.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from pipeline.atomic import write_json
from pipeline.errors import UserError
from pipeline.provenance import provenance

MANIFEST = "manifest.json"
# Config keys that hash a stage's input files, not user choices.
INPUT_SUFFIX = "_sha256"
UPSTREAM = "upstream_sha256"  #: added to every stage's config: its REQUIRES stages' configs


def config_hash(config: dict) -> str:
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def stage_dir(run_dir: Path, name: str) -> Path:
    return Path(run_dir) / name


def read_manifest(run_dir: Path, name: str) -> dict | None:
    path = stage_dir(run_dir, name) / MANIFEST
    return json.loads(path.read_text()) if path.exists() else None


def run_stage(stage: ModuleType, args, run_dir: Path, *, force: bool = False,
              log: Callable[[str], None] = print) -> dict:
    """Run ``stage`` (a module of ``stages/``) unless its outputs are current."""
    own = stage.config(args)
    # Upstream stages by config hash: when one reran with other settings (another mass, an
    # edited mesh), this stage's outputs were made from stale inputs.
    required = getattr(stage, "REQUIRES", ())
    config = {**own, UPSTREAM: upstream_sha256(run_dir, required)} if required else own
    # As JSON stores it (tuples become lists), so it compares equal to a reloaded manifest.
    config = json.loads(json.dumps(config, sort_keys=True, default=str))
    digest = config_hash(config)
    previous = read_manifest(run_dir, stage.NAME)
    if previous is not None and not force:
        # As the stage writes its config today (e.g. a method name older code kept as typed).
        then = getattr(stage, "normalize", lambda c: c)(previous.get("config", {}))
        changed = _changed(then, config)
        missing = _missing_outputs(stage, args, stage_dir(run_dir, stage.NAME))
        if not changed and not missing:
            log(f"{stage.NAME}: up to date ({stage_dir(run_dir, stage.NAME)}), skipped")
            return previous
        continues = getattr(stage, "continues", None)  # e.g. generate --extend
        if not changed:
            # Deleted by hand (a dataset, the asset cache): make them again. generate rebuilds
            # its files from its checkpoint without searching again.
            log(f"{stage.NAME}: {missing[0]} is missing, rerunning")
        elif all(key.endswith(INPUT_SUFFIX) for key in changed):
            # Only an input changed (an upstream stage reran): these outputs are stale.
            log(f"{stage.NAME}: its inputs changed ({', '.join(changed)}), rerunning")
        elif (continues is None or any(key.endswith(INPUT_SUFFIX) for key in changed)
              or not continues(stage_config(then), stage_config(config), args,
                               stage_dir(run_dir, stage.NAME))):
            was = describe_changes(changed, then, config)
            article = "an" if stage.NAME[0] in "aeiou" else "a"
            raise UserError(f"{stage_dir(run_dir, stage.NAME)} holds {article} {stage.NAME} run "
                            f"with another config ({was}); repeat the flags it ran with, pass "
                            f"--force {stage.NAME} to replace it, or choose another --run-dir")
    folder = stage_dir(run_dir, stage.NAME)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / MANIFEST).unlink(missing_ok=True)  # outputs are about to change
    started = time.time()
    outputs = stage.run(args, folder, log)
    manifest = {"stage": stage.NAME, "config": config, "config_hash": digest,
                "outputs": outputs, "started": started,
                "wall_seconds": round(time.time() - started, 3), **provenance()}
    write_json(folder / MANIFEST, manifest)
    return manifest


def _missing_outputs(stage: ModuleType, args, folder: Path) -> list[Path]:
    outputs = getattr(stage, "outputs", None)  # stage.outputs(args, folder) -> paths
    return [] if outputs is None else [p for p in outputs(args, folder) if not Path(p).exists()]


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


def upstream_sha256(run_dir: Path, names: tuple[str, ...]) -> str | None:
    """Hash of what the named stages made; None when one has not run.

    A stage is represented by its ``identity(run_dir)`` when it has one (ingest: the asset's
    contents, so that rebuilding a deleted cache or adding a config key changes nothing),
    otherwise by its config hash.
    """
    hashes = {}
    for name in names:
        manifest = read_manifest(run_dir, name)
        if manifest is None:
            return None
        identity = getattr(_stage_module(name), "identity", None)
        hashes[name] = identity(run_dir) if identity is not None else manifest["config_hash"]
    return config_hash(hashes)


def _stage_module(name: str) -> ModuleType | None:
    try:
        return importlib.import_module(f"stages.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"stages.{name}":
            raise
        return None  # a stage defined elsewhere (tests): its config hash stands for it


def stage_config(config: dict) -> dict:
    """A manifest's config as the stage's ``config(args)`` gave it (without what we added)."""
    return {k: v for k, v in config.items() if k != UPSTREAM}


def _changed(previous: dict, config: dict) -> list[str]:
    missing = object()  # a key that is absent differs from one that is None
    # An input hash that an older manifest lacks was not recorded then; it is not a change
    # (otherwise upgrading would rerun every finished search).
    return sorted(k for k in config.keys() | previous.keys()
                  if previous.get(k, missing) != config.get(k, missing)
                  and not (k.endswith(INPUT_SUFFIX) and k not in previous))
