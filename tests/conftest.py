import os
import sys

import pytest
import warp as wp

sys.path.insert(0, os.path.dirname(__file__))
wp.config.log_level = wp.LOG_WARNING


def pytest_addoption(parser):
  parser.addoption("--validation", action="store_true",
                   help="also run the validations marked `validation` (the finest resolutions, minutes each; not in CI)")


def pytest_collection_modifyitems(config, items):
  if config.getoption("--validation"):
    return
  skip = pytest.mark.skip(reason="the finest resolution of a validation (minutes on a CPU; the coarser ones run), "
                                "left out of the suite's 30-minute CI budget: run with --validation")
  for item in items:
    if "validation" in item.keywords:
      item.add_marker(skip)
