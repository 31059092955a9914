"""Executes examples/notebook.ipynb from a clean kernel (nbclient), as CI does; its
figures go to results/examples/notebook_*.svg. Fails on the first cell that raises.
Usage: python examples/run_notebook.py [--timeout SECONDS]"""

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

here = Path(__file__).resolve().parent
timeout = int(sys.argv[sys.argv.index("--timeout") + 1]) if "--timeout" in sys.argv else 600
nb = nbformat.read(here / "notebook.ipynb", as_version=4)
t0 = time.perf_counter()
NotebookClient(nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(here)}}).execute()
print(f"examples/notebook.ipynb: {len(nb.cells)} cells executed in {time.perf_counter() - t0:.1f} s")
