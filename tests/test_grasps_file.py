"""Replay's grasps file while it is made: committed chunks are resumed, anything written after
the last commit is removed, a missing chunk or an older partial file means starting over."""

from __future__ import annotations

from pipeline.core.resume import Progress
from pipeline.validation.grasps_file import FRESH, chunk_path, open_partial


def _state(chunks: int) -> dict:
    return {**FRESH, "done": 20 * chunks, "kept": 3 * chunks, "reproduced": chunks,
            "chunks": chunks}


def test_committed_chunks_resume_and_later_files_are_removed(tmp_path):
    folder, progress = tmp_path / ".grasps.h5.chunks", Progress(tmp_path / "p.json", "cfg")
    folder.mkdir()
    for i in range(3):
        chunk_path(folder, i).write_bytes(b"chunk")
    (folder / ".00003.h5.tmp").write_bytes(b"half")  # the chunk a kill interrupted
    progress.save(_state(2))  # chunk 2 was written but not committed
    logged = []
    state = open_partial(folder, progress, fresh=False, log=logged.append)
    assert state == _state(2) and logged == []
    assert sorted(p.name for p in folder.iterdir()) == ["00000.h5", "00001.h5"]


def test_a_missing_chunk_an_old_partial_file_or_fresh_start_over(tmp_path):
    folder, progress = tmp_path / "chunks", Progress(tmp_path / "p.json", "cfg")
    folder.mkdir()
    chunk_path(folder, 0).write_bytes(b"chunk")
    progress.save(_state(2))  # chunk 1 is gone
    logged = []
    assert open_partial(folder, progress, fresh=False, log=logged.append) == FRESH
    assert logged == [f"replay: {chunk_path(folder, 1)} is missing; starting over"]
    assert list(folder.iterdir()) == [] and not progress.path.exists()
    legacy = tmp_path / "grasps.h5.partial"
    legacy.write_bytes(b"old")
    progress.save({"done": 5})  # an older version's progress: no chunks
    assert open_partial(folder, progress, fresh=False, log=logged.append, legacy=legacy) == FRESH
    assert "older version is not resumed" in logged[-1] and not legacy.exists()
    chunk_path(folder, 0).write_bytes(b"chunk")
    progress.save(_state(1))
    assert open_partial(folder, progress, fresh=True, log=logged.append) == FRESH  # --force
    assert list(folder.iterdir()) == []
