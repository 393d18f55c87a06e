"""The paper's findings, checked against a comparison study's report.

Question: which of the paper's findings (§5.2, the 11 methods of its 100k study; §5.3, its
400k study of the ME variants) does our reduced study reproduce, on the medians over seeds?
The logic is ``pipeline.study.findings``; this writes its table.

Usage: python -m benchmarks.paper_findings [REPORT_JSON]
       (default: benchmarks/results/method_comparison/kuka_allegro__mug__budget3000/report.json)
Output: findings.md beside the report, also printed.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pipeline.study.findings import markdown
from pipeline.util.atomic import write_text
from pipeline.util.paths import REPO_ROOT

DEFAULT_REPORT = (REPO_ROOT / "benchmarks" / "results" / "method_comparison"
                  / "kuka_allegro__mug__budget3000" / "report.json")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else DEFAULT_REPORT
    if not path.exists():
        print(f"paper_findings: no report at {path}; run python -m benchmarks.paper_study first",
              file=sys.stderr)
        return 2
    text = markdown(json.loads(path.read_text()), path.parent)
    write_text(path.parent / "findings.md", text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
