"""End-to-end runs of the node set: the helpers of tests/nodes."""

from __future__ import annotations

import sys
from pathlib import Path

_nodes = str(Path(__file__).resolve().parents[1] / "nodes")
if _nodes not in sys.path:
    sys.path.insert(0, _nodes)
