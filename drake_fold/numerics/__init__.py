"""Speed plumbing of the numeric cores, in one place: numba kernels and their helpers
(``compiled``), small-vector fast paths (``vec``), copy-on-write snapshots (``frozen``), filterpy
copies (``fast_copy``) and diagonal-covariance algebra (``diagonal_linalg``). Each is checked
against the plain NumPy it replaces, to the bit where the numbers must agree."""
