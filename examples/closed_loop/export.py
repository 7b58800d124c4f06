"""Write the closed loop's two exports: the plant (gen/plant) and the controller (gen/ctrl).

Both are rpgeom's rigid body (I = 1, 2, 3) for the Cortex-M4F target (float, parameters
baked in): the plant conservative (lam = 0: only its implicit-midpoint step is used), the
controller with lam = 0.5 (only its dissipative field is used, as the control torque).
Run from this directory: ``python export.py``.
"""

import sys
from pathlib import Path

import rpgeom
from rpgeom.dynamics.export import export_system

PLANT = {"lam": 0.0}
CONTROLLER = {"lam": 0.5}


def main(out: Path) -> None:
    export_system(rpgeom.systems.get("rigid_body", **PLANT), out / "plant",
                  target="cortex-m4f", c_name="plant")
    export_system(rpgeom.systems.get("rigid_body", **CONTROLLER), out / "ctrl",
                  target="cortex-m4f", c_name="ctrl")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("gen"))
