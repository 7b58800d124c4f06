"""The tutorial notebook runs from top to bottom and shows what it promises.

``docs/notebook_tutorial.ipynb`` is stored without outputs; this test executes it with
nbclient (the docs build executes it again through myst-nb) so it never rots.
"""

from __future__ import annotations

from pathlib import Path

import nbclient
import nbformat

NOTEBOOK = Path(__file__).resolve().parent.parent / "docs" / "notebook_tutorial.ipynb"


def _outputs(nb, mime):
    return [o["data"][mime] for c in nb.cells if c.cell_type == "code" for o in c.outputs
            if o.get("output_type") == "execute_result" and mime in o.get("data", {})]


def test_notebook_executes_and_displays_its_objects(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        "the notebook is stored without outputs"
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.get("output_type") == "error"]
    assert not errors, errors
    latex = "\n".join(_outputs(nb, "text/latex"))
    html = "\n".join(_outputs(nb, "text/html"))
    assert "[L_{1}, L_{2}] &= L_{3}" in latex            # the algebra
    assert r"\Gamma^{12}_{3} &= - \frac{1}{2}" in latex   # the connection
    assert "every law holds" in html                       # check_system's report
    assert "Linearization: asymptotically stable" in html
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if "image/png" in o.get("data", {})]
    assert images, "the trajectory figure is drawn"
    streams = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                      for o in c.outputs if o.get("output_type") == "stream")
    assert streams.startswith("completed")
    # the physical statement of the notebook, checked by its own computation
    assert "relaxed about L3, the axis of largest inertia: True" in streams
