"""Studies that reproduce the paper's results (``sitl study paper``)."""
