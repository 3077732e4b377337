"""One module per ``drake-fold`` sub-command; each defines ``register(subparsers)``."""
