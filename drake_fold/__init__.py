"""drake_fold: a Drake-based controller with which a person and a KUKA LWR IV+ fold a fabric.

See README.md for the commands and ../ARCHITECTURE.md (shared) for the map of systems.
"""

__version__ = "0.1.0"
