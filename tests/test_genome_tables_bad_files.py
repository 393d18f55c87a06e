"""--init-from on a damaged or foreign table: one line naming the file, the column and the line,
from ``generate``'s configure step (before any stage runs), and the file left as it was."""

from __future__ import annotations

import pytest

from pipeline.cli import main
from pipeline.seeding.genome_tables import read_init_from
from pipeline.util.errors import UserError

GENES = ",".join(f"gene_{k}" for k in range(18))
HEADER = f"cell,success,fitness,{GENES}"


def _row(genes: list[str], cell: str = "0", success: str = "True") -> str:
    return f"{cell},{success},0.5,{','.join(genes)}"


GOOD = ["0.1"] * 18

# (file text, a fragment of the error)
CASES = {
    "words": (f"{HEADER}\n{_row(GOOD)}\n{_row(['left'] + ['up'] * 17)}\n",
              "has genes that are not numbers in [-1, 1]: gene_0 on line 3 is 'left'"),
    "one word": (f"{HEADER}\n{_row(GOOD[:17] + ['high'])}\n",
                 "gene_17 on line 2 is 'high'"),
    "nan": (f"{HEADER}\n{_row(['nan'] + GOOD[1:])}\n", "gene_0 on line 2 is 'nan'"),
    "infinite": (f"{HEADER}\n{_row(GOOD[:5] + ['-inf'] + GOOD[6:])}\n",
                 "gene_5 on line 2 is '-inf'"),
    "overflow": (f"{HEADER}\n{_row(['1e400'] + GOOD[1:])}\n", "gene_0 on line 2 is '1e400'"),
    "out of range": (f"{HEADER}\n{_row(['1.5'] + GOOD[1:])}\n", "gene_0 on line 2 is '1.5'"),
    "blank gene": (f"{HEADER}\n{_row([''] + GOOD[1:])}\n", "gene_0 on line 2 is ''"),
    "empty": ("", "is empty (a genome table has a header line"),
    "blank lines only": ("\n\n \n", "is empty"),
    "wrong columns": ("name,score\ndrill,3\n", "is not a genome table (no gene_0 … columns"),
    "gene count": (f"cell,success,{GENES},gene_18\n0,True,{','.join(GOOD + ['0.1'])}\n",
                   "holds 19-gene genomes; kuka_wsg50 needs 18"),
    "gene gap": (HEADER.replace("gene_3,", "gene_30,") + f"\n{_row(GOOD)}\n",
                 "gene_3 is missing"),
    "gene twice": (HEADER.replace("gene_3,", "gene_2,") + f"\n{_row(GOOD)}\n",
                   "gene_2 is there twice"),
    "short row": (f"{HEADER}\n{_row(GOOD)}\n{_row(GOOD[:10])}\n",
                  "line 3 has 13 fields, its header 21"),
    "long row": (f"{HEADER}\n{_row(GOOD + ['0.2', '0.3'])}\n", "line 2 has 23 fields"),
    "semicolons": (f"{HEADER}\n{_row(GOOD)}\n".replace(",", ";"),
                   "is not comma-separated (its header is separated by ';')"),
    "cell word": (f"{HEADER}\n{_row(GOOD, cell='A1')}\n",
                  "has a cell that is not a whole number: cell on line 2 is 'A1'"),
    "success word": (f"{HEADER}\n{_row(GOOD, success='maybe')}\n",
                     "has a success that is not True or False: success on line 2 is 'maybe'"),
    "header only": (f"{HEADER}\n", "holds no successful genome"),
}


@pytest.mark.parametrize("case", CASES)
def test_a_bad_table_is_one_line_naming_what_is_wrong(case, tmp_path):
    text, message = CASES[case]
    table = tmp_path / "seeds.csv"
    table.write_text(text)
    with pytest.raises(UserError) as err:
        read_init_from(table, "kuka_wsg50", 18)
    assert message in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith(f"--init-from {table}")
    assert table.read_text() == text


def test_a_binary_file_is_not_a_table(tmp_path):
    table = tmp_path / "seeds.csv"
    table.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff" * 20)
    with pytest.raises(UserError, match="is not a text file"):
        read_init_from(table, "kuka_wsg50", 18)


def test_a_good_table_still_reads_with_blank_lines_and_quotes(tmp_path):
    table = tmp_path / "seeds.csv"
    quoted = ",".join(f'"{g}"' for g in ["-0.25"] + GOOD[1:])
    table.write_text(f"\ufeff{HEADER}\n\n{_row(GOOD, cell='4')}\n4,true,0.1,{quoted}\n"
                     f"{_row(['0.3'] * 18, cell='5', success='False')}\n")
    seeds = read_init_from(table, "kuka_wsg50", 18)
    assert seeds.genomes.shape == (2, 18) and seeds.genomes[1, 0] == -0.25
    assert list(seeds.cells) == [4, 4]


@pytest.mark.parametrize("command", ["generate", "dataset"])
def test_the_command_stops_before_any_stage_runs(command, tmp_path, capsys):
    table = tmp_path / "seeds.csv"
    table.write_text(CASES["words"][0])
    run = tmp_path / "run"
    status = main([command, "--robot", "kuka_wsg50", "--object", "power_drill",
                   "--run-dir", str(run), "--init-from", str(table)])
    assert status == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: --init-from {table} has genes")
    assert not run.exists()  # not even ingest ran
