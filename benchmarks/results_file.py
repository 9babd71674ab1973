"""Where the benchmarks write their figures."""

import json


def save(path, results):
  """Writes the results so far; the benchmarks call it after every case, so a run cut off by a
  time limit keeps the cases that finished."""
  if path:
    with open(path, "w") as f:
      json.dump(results, f, indent=1)
