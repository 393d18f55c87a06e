"""Quality-Diversity search on pyribs: archives, the paper's metrics, emitters and methods."""
