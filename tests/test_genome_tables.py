"""--init-from: another run's successful genomes, read and checked (tables of generate)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pipeline.seeding.genome_tables import read_init_from
from pipeline.util.errors import UserError


def _table(path, genomes, success=None, cells=None):
    genomes = np.asarray(genomes, float)
    frame = pd.DataFrame({"cell": cells if cells is not None else range(len(genomes)),
                          "success": True if success is None else success})
    for k in range(genomes.shape[1]):
        frame[f"gene_{k}"] = genomes[:, k]
    path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(path, index=False)
    return path


def _run(tmp_path, genomes, robot="kuka_wsg50", **kw):
    folder = tmp_path / "run" / "generate"
    _table(folder / "successes.csv", genomes, **kw)
    (folder / "manifest.json").write_text(json.dumps({"config": {"robot": robot}}))
    return tmp_path / "run"


def test_a_run_directory_gives_its_distinct_successes_one_per_cell_first(tmp_path):
    rng = np.random.default_rng(0)
    genomes = rng.uniform(-1, 1, (6, 18))
    genomes[5] = genomes[0]  # found twice: kept once
    run = _run(tmp_path, genomes, success=[True, True, False, True, True, True],
               cells=[3, 3, 4, 5, 6, 3])
    seeds = read_init_from(run, "kuka_wsg50", 18)
    np.testing.assert_array_equal(seeds.genomes, genomes[[0, 1, 3, 4]])
    assert seeds.settings()["genomes"] == 4 and len(seeds.settings()["sha256"]) == 64
    first = seeds.initial(3, seed=0)
    # the first three come from three different cells (3, 5 and 6), in a seeded order
    assert {tuple(g) for g in first} <= {tuple(genomes[i]) for i in (0, 1, 3, 4)}
    cells = [int(seeds.cells[np.flatnonzero((seeds.genomes == g).all(axis=1))[0]])
             for g in first]
    assert sorted(cells) == [3, 5, 6]
    np.testing.assert_array_equal(first, seeds.initial(3, seed=0))
    assert len(seeds.initial(100, seed=1)) == 4


@pytest.mark.parametrize("case, message", [
    ("missing", "does not exist"),
    ("empty_run", "no generate/successes.csv or generate/success_archive.csv"),
    ("not_a_table", "not a genome table"),
    ("other_robot", "searched with robot kuka_allegro, not kuka_wsg50"),
    ("genome_size", "holds 19-gene genomes; kuka_wsg50 needs 18"),
    ("no_success", "holds no successful genome"),
    ("out_of_range", "not numbers in [-1, 1]"),
])
def test_unusable_sources_are_one_clear_line(tmp_path, case, message):
    rng = np.random.default_rng(1)
    if case == "missing":
        source = tmp_path / "nowhere"
    elif case == "empty_run":
        (tmp_path / "run" / "generate").mkdir(parents=True)
        source = tmp_path / "run"
    elif case == "not_a_table":
        source = tmp_path / "x.csv"
        source.write_text("a,b\n1,2\n")
    elif case == "other_robot":
        source = _run(tmp_path, rng.uniform(-1, 1, (2, 18)), robot="kuka_allegro")
    elif case == "genome_size":
        source = _table(tmp_path / "t.csv", rng.uniform(-1, 1, (2, 19)))
    elif case == "no_success":
        source = _run(tmp_path, rng.uniform(-1, 1, (2, 18)), success=[False, False])
    else:
        source = _table(tmp_path / "t.csv", np.full((2, 18), 1.5))
    with pytest.raises(UserError, match=message.replace("[", r"\[").replace("]", r"\]")) as err:
        read_init_from(source, "kuka_wsg50", 18)
    assert "\n" not in str(err.value) and "--init-from" in str(err.value)
