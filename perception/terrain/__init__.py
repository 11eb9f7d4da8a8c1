"""Terrain from servo position errors (§2.2.3, §4.2.1): pure functions, no I/O.

features    240 gait-phase features per cycle, the mean of the last k cycles (FEATURE_VERSION)
classes     generic classes On / Off / Off_left / Off_right (Eq. 4.1) and the sub-terrain map
classifier  scaler + SVC, cross-validation, skops (de)serialisation
report      confusion matrices as dict / text / PNG bytes
dataset     the JSON Lines gait-cycle record format (files: server/terrain/dataset.py)
synthetic   made-up cycles for tests and benchmarks
"""
