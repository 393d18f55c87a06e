"""The run: the stage contract, the runner, the run folder, resumable progress, executors,
and every rule for reading what older versions wrote."""
