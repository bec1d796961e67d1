"""Literature baselines that seed 001 (Section V) compares against, as registered controllers.

- :mod:`lightwell.controllers.baselines.shim` — ``shim``: Shim, Lee & Kweon, IROS 2014: γ-corrected
copies
  of the current frame scored by gradient information, a 5th-order polynomial fit, feedback update.
- :mod:`lightwell.controllers.baselines.kim` — ``kim``: Kim, Cho & Kim, ICRA 2018 / T-RO 2020:
entropy-
  weighted gradient of images synthesised from seed frames, Bayesian optimisation of exposure and
  gain.

Each module's docstring says what follows the paper and what is our reading.
"""
