"""Whole jobs composed of the layers below: the demo, benchmarks, evaluation with its
report files, and recorded drives.
"""
