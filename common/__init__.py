"""Mechanisms every package uses and that import nothing of the project: the validation engine
(``schema``), the flat-array layouts (``layout``) and the numba switch (``jit``)."""
