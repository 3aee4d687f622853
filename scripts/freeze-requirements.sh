#!/usr/bin/env bash
# Rewrite requirements.txt from what .venv holds (real distributions only: the ROS wheels also
# carry inner .egg-info records such as rclpy==7.1.5 that are not on PyPI and must not be pinned).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
{
  echo "# Pinned, complete set installed by scripts/setup.sh into .venv (CPython 3.11)."
  echo "# Direct dependencies and why: see README 'Dependencies'. Regenerate with scripts/freeze-requirements.sh."
  .venv/bin/python - <<'PY'
import importlib.metadata as md
# the peers of bench/ are not product dependencies
bench = {l.split("==")[0].strip().lower() for l in open("bench/requirements.txt") if l.strip() and not l.startswith("#")}
out = set()
for d in md.distributions():
    path = str(getattr(d, "_path", ""))
    name = d.metadata["Name"]
    if path.endswith(".egg-info") or name == "pip" or name.lower() in bench:
        continue
    out.add(f"{name}=={d.version}")
print("\n".join(sorted(out, key=str.lower)))
PY
} > requirements.txt
