"""Evaluation matrices shipped with the project (TOML; see backend/evaluate/matrix.py)."""
