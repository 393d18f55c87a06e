"""The comparison study: runs, statistics, report and the paper's findings."""
