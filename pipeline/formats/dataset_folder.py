"""What export owns in a dataset folder: the files it wrote, listed with their hashes.

A dataset folder is shared with its user: the README's training recipe, a user's notes or a
trained policy may sit beside the files export wrote. So export never swaps the whole folder.
It lists every file it writes in ``export_files.json`` (path → sha256, written last: a folder
without it is not complete), and replacing a dataset deletes and writes exactly those files:

* a file export listed and nobody changed since is ours: it may be deleted or replaced;
* every other file and folder is the user's: it stays where it is, and a new export that would
  write over it refuses, naming it;
* a copied ``dataset_info.json`` or ``export_files.json`` owns nothing: only files whose
  content matches the list are ours.

The swap is journalled in ``.qd-grasp-replacing/`` inside the folder (the old and new lists),
so an export killed halfway leaves a folder that does not look complete and that the next
export still knows how to finish. Datasets exported before the list existed are read through
``pipeline.core.compat.legacy_dataset_entries``.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
from collections.abc import Mapping
from pathlib import Path

from pipeline.core import compat
from pipeline.objects.catalogue import file_sha256
from pipeline.util.atomic import write_json
from pipeline.util.errors import UserError

LIST_NAME = "export_files.json"  #: the files export wrote, with their hashes; written last
JOURNAL = ".qd-grasp-replacing"  #: the old and new lists while a dataset is being replaced
INFO_NAME = "dataset_info.json"
#: an old export wrote its card a moment after dataset_info.json; a minute covers it
LEGACY_SLACK_S = 60.0

#: path (relative, POSIX) → the hashes its content may have and still be ours
Owned = Mapping[str, frozenset[str]]


def _regular_files(folder: Path) -> list[Path]:
    """Every regular file under ``folder``, sorted, without following symbolic links (a link is
    nobody's file, and what it points to is never ours)."""
    out = []
    for root, dirs, files in os.walk(folder, followlinks=False):
        dirs[:] = [d for d in dirs if not os.path.islink(os.path.join(root, d))]
        out += [Path(root) / f for f in files if not os.path.islink(os.path.join(root, f))]
    return sorted(out)


@functools.lru_cache(maxsize=4096)
def _cached_sha256(path: str, size: int, mtime_ns: int, inode: int) -> str:
    return file_sha256(Path(path))


def _sha256(path: Path) -> str:
    """A file's sha256, computed once per version of the file: one command checks a dataset
    several times (configure, before the first stage, reuse, export) and it may be gigabytes."""
    stat = os.stat(path)
    return _cached_sha256(str(path), stat.st_size, stat.st_mtime_ns, stat.st_ino)


def _hashed(folder: Path, paths: list[Path]) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): _sha256(p) for p in paths if p.is_file()}


def file_table(folder: Path) -> dict[str, str]:
    """Every regular file under ``folder`` (relative POSIX path → sha256), sorted; the list and
    the journal themselves excepted."""
    folder = Path(folder)
    return {rel: digest for rel, digest in _hashed(folder, _regular_files(folder)).items()
            if rel != LIST_NAME and not rel.startswith(f"{JOURNAL}/")}


def legacy_table(folder: Path) -> dict[str, str] | None:
    """The files of a dataset exported before the list existed (what is there now), or None."""
    folder = Path(folder)
    entries = compat.legacy_dataset_entries(folder)
    if entries is None:
        return None
    paths = []
    for name in entries:
        path = folder / name
        if path.is_symlink():
            continue
        paths += _regular_files(path) if path.is_dir() else [path]
    # Inside lerobot/ and scene/, a file made well after the export is a user's addition.
    exported = (folder / INFO_NAME).stat().st_mtime + LEGACY_SLACK_S
    return _hashed(folder, [p for p in paths if p.is_file() and p.stat().st_mtime <= exported])


def seal(staging: Path) -> dict[str, str]:
    """List every file of the finished ``staging`` folder in its ``export_files.json``; returns
    the table."""
    table = file_table(staging)
    write_json(Path(staging) / LIST_NAME, {"producer": compat.PRODUCER, "files": table})
    return table


def _listed(path: Path) -> dict[str, str] | None:
    """The table of an ``export_files.json`` (or a journal's list); None if absent or damaged."""
    try:
        data = json.loads(Path(path).read_text())
        files = data["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if data.get("producer") != compat.PRODUCER or not isinstance(files, dict):
        return None
    if not all(isinstance(k, str) and isinstance(v, str) and _safe(k) for k, v in files.items()):
        return None
    return files


def _safe(rel: str) -> bool:
    """A listed path that stays inside the folder (a damaged or hostile list must not name
    ../../home)."""
    parts = Path(rel).parts
    return bool(parts) and not Path(rel).is_absolute() and ".." not in parts


def owned(folder: Path) -> Owned | None:
    """What export wrote in ``folder``, as the list (or an interrupted swap's journal) records
    it; None when export never finished writing there (the folder is not ours)."""
    folder = Path(folder)
    listed = _listed(folder / LIST_NAME)
    journal = [t for t in (_listed(folder / JOURNAL / n) for n in ("old.json", "new.json"))
               if t is not None]
    if listed is None and not journal:
        legacy = legacy_table(folder)
        return None if legacy is None else {rel: frozenset({h}) for rel, h in legacy.items()}
    tables = ([listed] if listed is not None else []) + journal
    merged: dict[str, set[str]] = {}
    for table in tables:
        for rel, digest in table.items():
            merged.setdefault(rel, set()).add(digest)
    return {rel: frozenset(hashes) for rel, hashes in merged.items()}


def is_dataset(folder: Path) -> bool:
    """Whether ``folder`` holds a dataset export wrote (complete, or interrupted while being
    replaced): its list, its journal or a legacy dataset's files."""
    return owned(folder) is not None


def damage(folder: Path) -> list[str]:
    """What is wrong with a finished dataset: listed files that are missing or changed since
    export wrote them (empty when every file is as written)."""
    listed = _listed(Path(folder) / LIST_NAME)
    if listed is None:
        return [f"{Path(folder) / LIST_NAME} is missing"]
    out = []
    for rel, digest in listed.items():
        path = Path(folder) / rel
        if not path.is_file():
            out.append(f"{path} is missing")
        elif _sha256(path) != digest:
            out.append(f"{path} changed since export wrote it")
    return out


def _ours(path: Path, hashes: frozenset[str]) -> bool:
    return path.is_file() and not path.is_symlink() and _sha256(path) in hashes


def changed_files(folder: Path) -> list[Path]:
    """Files export wrote in ``folder`` that someone changed since (a replacement would
    overwrite them, so it refuses)."""
    have = owned(folder) or {}
    return [Path(folder) / rel for rel, hashes in sorted(have.items())
            if (Path(folder) / rel).exists() and not _ours(Path(folder) / rel, hashes)]


def collisions(new: Mapping[str, str], destination: Path, have: Owned) -> list[Path]:
    """Paths of ``destination`` that writing the files ``new`` would overwrite although they
    are not ours: a user's file (or a changed one of ours) at a path export writes, or a file
    where export needs a folder."""
    destination, out = Path(destination), set()
    for rel in new:
        path = destination / rel
        if path.is_symlink() or path.is_dir() or (
                path.exists() and not _ours(path, have.get(rel, frozenset()))):
            out.add(path)
        for parent in Path(rel).parents:
            folder = destination / parent
            if parent != Path(".") and (folder.is_symlink() or (folder.exists()
                                                                 and not folder.is_dir())):
                out.add(folder)
    return sorted(out)


def install(staging: Path, destination: Path) -> None:
    """Move the sealed dataset ``staging`` into ``destination``, replacing only what export
    wrote there; every other file stays.

    Raises:
        UserError: a file that is not ours is where the new dataset writes (nothing moved).
    """
    staging, destination = Path(staging), Path(destination)
    new = _listed(staging / LIST_NAME)
    if new is None:
        raise ValueError(f"{staging} is not sealed")  # a bug of ours, not the user's
    if not destination.exists():
        destination.parent.mkdir(parents=True, exist_ok=True)
        staging.rename(destination)  # one rename: the dataset appears complete or not at all
        return
    have = owned(destination) or {}
    clash = collisions(new, destination, have)
    if clash:
        shown = ", ".join(str(p) for p in clash[:3]) + (f" and {len(clash) - 3} more"
                                                       if len(clash) > 3 else "")
        raise UserError(f"export would overwrite {shown}, which export did not write (or which "
                        f"changed since it did); move them out of {destination} and rerun")
    _journal(destination, have, new, _run_dir(staging / INFO_NAME))
    # From here the folder does not look complete: the list is what says it is.
    (destination / LIST_NAME).unlink(missing_ok=True)
    for rel, hashes in have.items():
        if _ours(destination / rel, hashes):
            (destination / rel).unlink()
    for rel in new:
        target = destination / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / rel, target)
    _remove_empty_folders(destination, have)
    os.replace(staging / LIST_NAME, destination / LIST_NAME)  # last: now it is complete
    shutil.rmtree(destination / JOURNAL, ignore_errors=True)


def _journal(destination: Path, have: Owned, new: Mapping[str, str], run_dir: str | None) -> None:
    """Record both lists before anything moves, so a killed swap can be finished later (the
    files of either list are ours). A journal left by an earlier swap keeps its old list."""
    journal = destination / JOURNAL
    journal.mkdir(exist_ok=True)
    old = {rel: sorted(h)[0] for rel, h in have.items()
           if (destination / rel).is_file() and _ours(destination / rel, h)}
    previous = _listed(journal / "old.json") or {}
    write_json(journal / "old.json", {"producer": compat.PRODUCER, "files": {**previous, **old}})
    write_json(journal / "new.json", {"producer": compat.PRODUCER, "files": dict(new),
                                      "run_dir": run_dir})


def _run_dir(info_path: Path) -> str | None:
    try:
        return compat.dataset_run_dir(json.loads(Path(info_path).read_text()))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def interrupted_run(folder: Path) -> str | None:
    """The run directory whose export was killed while it replaced the dataset in ``folder``
    (the journal names it); None when no replacement was interrupted there."""
    folder = Path(folder)
    if (folder / LIST_NAME).exists():
        return None
    try:
        return json.loads((folder / JOURNAL / "new.json").read_text()).get("run_dir")
    except (OSError, ValueError, AttributeError):
        return None


def _remove_empty_folders(destination: Path, have: Owned) -> None:
    """Folders that held only our old files and are empty now (a user's folders stay, and so
    does any folder with a user's file in it)."""
    folders = {destination / parent for rel in have for parent in Path(rel).parents
               if parent != Path(".")}
    for folder in sorted(folders, key=lambda p: len(p.parts), reverse=True):
        if folder.is_dir() and not folder.is_symlink() and not any(folder.iterdir()):
            folder.rmdir()


def check_replaceable(destination: Path, flag: str = "--dataset-dir") -> None:
    """Refuse, before any work, a destination export may not write into: a file, a folder of
    someone else's that is not empty, or a dataset whose files someone changed (``flag``: the
    option that named the destination, for the message).

    Raises:
        UserError: with the reason and the way out.
    """
    destination = Path(destination)
    if not destination.exists():
        return
    if not destination.is_dir():
        raise UserError(f"{flag} {destination} is a file; choose a folder")
    if not is_dataset(destination):
        if any(destination.iterdir()):
            raise UserError(f"{destination} exists and is not a qd-grasp dataset (no "
                            f"{LIST_NAME} of ours); refusing to write into it whatever the "
                            f"flags; choose another {flag} or move it away")
        return
    changed = changed_files(destination)
    if changed:
        raise UserError(f"{changed[0]} changed since export wrote it"
                        + (f" (and {len(changed) - 1} more)" if len(changed) > 1 else "")
                        + "; export would overwrite it: move it out of the dataset folder to "
                          "keep it, or delete it, and rerun")
