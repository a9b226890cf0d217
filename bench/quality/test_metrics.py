"""pytest entry for the metric self-test: python3 -m pytest bench/quality/test_metrics.py"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import metrics  # noqa: E402


def test_self_test():
    assert metrics.self_test() == 0
