"""Speed and sanity studies: each module answers one question (its docstring says which) and
writes its results under benchmarks/results/<name>/. Run as ``python -m benchmarks.<name>``
from the repository root, after ``make setup``."""
