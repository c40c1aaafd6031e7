"""Reads a mesh with meshio and prints its point and cell counts as JSON.

Usage: python msh_counts.py FILE
Prints {"points": N, "tetra": N, "tetra10": N, "triangle": N, "triangle6": N, "cells": {...}}.
"""
import json
import sys

import meshio

m = meshio.read(sys.argv[1])
cells = {}
for block in m.cells:
    cells[block.type] = cells.get(block.type, 0) + len(block.data)
print(json.dumps({
    "points": len(m.points),
    "tetra": cells.get("tetra", 0) + cells.get("tetra10", 0),
    "tetra10": cells.get("tetra10", 0),
    "triangle": cells.get("triangle", 0) + cells.get("triangle6", 0),
    "cells": cells,
}))
