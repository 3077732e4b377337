"""Fault injection on the simulated cell and the judging of each run (``drake-fold faults``).

:mod:`~drake_fold.faults.core` (pure functions) → :mod:`~drake_fold.faults.systems` (the
injectors) → :mod:`~drake_fold.faults.inject` (wiring between station and controller) →
:mod:`~drake_fold.faults.suite` (the scenarios of ``scenarios.yaml``, one run each) →
:mod:`~drake_fold.faults.judge` (pass/fail figures). See ``docs/faults.md``.
"""
