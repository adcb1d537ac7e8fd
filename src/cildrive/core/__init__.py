"""The bottom layer: what every other layer shares and nothing else.

Errors, driving purposes, episode outcomes, units and the vehicle's constants, file
I/O (atomic writes, JSON), provenance, number checks and the typed config loader. Nothing
here imports another cildrive layer (``docs/architecture.md``).
"""
