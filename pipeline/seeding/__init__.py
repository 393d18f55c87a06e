"""Where a search's fresh genomes come from beyond the paper: the object prior and --init-from's
genome tables."""
