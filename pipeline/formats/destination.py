"""Where export may write a dataset, and the replacement of one: which run a dataset folder
came from, the rules for replacing it (``--force``, ``--extend``), and the staging folder the
new dataset is built in before ``pipeline.formats.dataset_folder`` moves its files into place.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

from pipeline.core import compat
from pipeline.core.rundir import RunDir
from pipeline.core.runner import INPUT_SUFFIX, read_manifest, stage_config
from pipeline.formats import dataset_folder
from pipeline.util.errors import UserError
from pipeline.util.lock import exclusive


def _run_root(run_dir: Path | RunDir) -> str:
    return str((run_dir if isinstance(run_dir, RunDir) else RunDir(run_dir)).root.resolve())


def exported_from(destination: Path, run_dir: Path | RunDir) -> bool:
    """Whether the dataset at ``destination`` is an earlier export of this run: same run
    directory, and a generate run of the same config that has only grown (``--extend``); or an
    export of this run that was killed while it replaced the dataset. Then it is stale output of
    this run and may be replaced without ``--force``."""
    run = run_dir if isinstance(run_dir, RunDir) else RunDir(run_dir)
    if dataset_folder.interrupted_run(destination) == _run_root(run):
        return True
    try:
        info = json.loads((Path(destination) / "dataset_info.json").read_text())
        then = compat.generate_settings(stage_config(info["stages"]["generate"]["config"]))
        source = compat.dataset_run_dir(info)
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False
    now = (read_manifest(run, "generate") or {}).get("config")
    now = None if now is None else {
        k: v for k, v in compat.generate_settings(stage_config(now)).items()
        if not compat.unrecorded_input(k, then, INPUT_SUFFIX)}
    return (source == _run_root(run) and now is not None
            and {**then, "budget": now.get("budget")} == now
            and then.get("budget", 0) <= now.get("budget", 0))


def source_run(destination: Path) -> str | None:
    """The run directory the dataset at ``destination`` came from, as far as it says."""
    interrupted = dataset_folder.interrupted_run(destination)
    if interrupted is not None:
        return interrupted
    try:
        return compat.dataset_run_dir(json.loads((Path(destination) / "dataset_info.json")
                                                 .read_text()))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def check_before_search(destination: Path, run: RunDir, forced: bool, shown: Path) -> None:
    """What can be refused before any stage runs: a destination export may not write into, or
    (without ``--force``) a dataset another run directory exported.

    Raises:
        UserError: with the reason and the way out.
    """
    dataset_folder.check_replaceable(destination)
    if (not forced and dataset_folder.is_dataset(destination)
            and source_run(destination) != _run_root(run)):
        raise _other_dataset(shown, run)


def check_destination(destination: Path, run: RunDir, forced: bool, shown: Path) -> None:
    """At export time: an empty or new folder or a dataset this tool wrote; without --force,
    only an earlier export of this very run (the same search, perhaps grown).

    Raises:
        UserError: the destination holds something else.
    """
    dataset_folder.check_replaceable(destination)
    if (dataset_folder.is_dataset(destination) and not forced
            and not exported_from(destination, run)):
        raise _other_dataset(shown, run)


def _other_dataset(destination: Path, run: RunDir) -> UserError:
    return UserError(f"{destination} holds another qd-grasp dataset, not an earlier export of "
                     f"{run}; pass --force export to replace it")


def replacing(destination: Path, run: RunDir, forced: bool, shown: Path
              ) -> contextlib.AbstractContextManager[Path]:
    """A staging folder beside ``destination`` to build the dataset in; when the ``with``
    block ends normally, its files replace export's files at ``destination``. Holds the
    destination's lock throughout; the staging folder is removed whatever happens.

    Raises:
        UserError: the destination may not be written (``check_destination``).
    """
    return staged(destination, shown,
                  lambda: check_destination(destination, run, forced, shown))


@contextlib.contextmanager
def staged(destination: Path, shown: Path, check: Callable[[], None]) -> Iterator[Path]:
    """:func:`replacing` with the replacement rules ``check`` enforces (it raises), called
    under the destination's lock: export's for a run, ``merge``'s for a merged dataset."""
    with exclusive(destination.parent, "dataset destination",
                   lock_name=f".{destination.name}.lock", shown=shown):
        check()
        remove_stale_staging(destination)
        staging = destination.with_name(f".{destination.name}.partial-{os.getpid()}")
        staging.mkdir(parents=True)
        try:
            yield staging
            dataset_folder.seal(staging)
            dataset_folder.install(staging, destination)
        finally:
            shutil.rmtree(staging, ignore_errors=True)


def remove_stale_staging(destination: Path) -> None:
    """Delete staging folders of this destination left by exports that were killed."""
    for staging in destination.parent.glob(f".{destination.name}.partial-*"):
        pid = staging.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(staging, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, as another user's
        return True
    return True
