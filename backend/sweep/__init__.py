"""Sweeps and tuning on Ray: the evaluation matrix's runs as Ray tasks (``lightwell sweep``) and
controller tuning with Ray Tune and Optuna (``lightwell tune``). Ray is the optional ``sweep``
extra; nothing else in Lightwell imports it."""
