"""The notebook writes its figures into results/examples/ of the repository it is in,
wherever its kernel was started (from the repository's root too, whose ../results would
be outside it); where it cannot tell, it writes nothing. Runs the notebook's setup cell
alone, in a fresh interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from conftest import REPO

NOTEBOOK = REPO / "examples" / "notebook.ipynb"
FIGURES = REPO / "results" / "examples"


def setup_cell() -> str:
    cells = json.loads(NOTEBOOK.read_text())["cells"]
    return "".join(next(c for c in cells if c["cell_type"] == "code")["source"])


def run_setup(cwd, **env):
    clean = {k: v for k, v in os.environ.items()
             if k not in ("KERS_OPT_FIGURES", "JPY_SESSION_NAME")}
    return subprocess.run([sys.executable, "-c", setup_cell()], cwd=cwd, capture_output=True,
                          text=True, env={**clean, **env})


@pytest.mark.parametrize("where", ["examples", "root", "elsewhere, named by Jupyter"])
def test_the_figures_go_beside_the_notebook(tmp_path, where):
    cwd, env = {"examples": (REPO / "examples", {}), "root": (REPO, {}),
                "elsewhere, named by Jupyter": (tmp_path, {"JPY_SESSION_NAME": str(NOTEBOOK)})}[where]
    r = run_setup(cwd, **env)
    for outside in (tmp_path.parent / "results", REPO.parent / "results" / "examples"):
        assert not outside.exists(), f"wrote {outside}"
    assert r.returncode == 0, r.stderr
    assert f"figures go to {FIGURES}\n" in r.stdout, r.stdout


def test_nothing_is_written_where_the_notebook_cannot_be_found(tmp_path):
    cwd = tmp_path / "work"
    cwd.mkdir()
    r = run_setup(cwd)
    assert r.returncode != 0 and "cannot tell where this notebook is" in r.stderr, r.stderr
    assert not (tmp_path / "results").exists() and list(cwd.iterdir()) == []


def test_kers_opt_figures_overrides_the_folder(tmp_path):
    r = run_setup(tmp_path, KERS_OPT_FIGURES=str(tmp_path / "figs"))
    assert r.returncode == 0 and (tmp_path / "figs").is_dir(), r.stderr
