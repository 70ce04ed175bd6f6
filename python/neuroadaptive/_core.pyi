"""Type stubs for the compiled extension `neuroadaptive._core` (checked by mypy.stubtest)."""

import numpy as np
import numpy.typing as npt

__version__: str

# --- cmac (rust/py/cmac.rs) ---

# --- plant and sensors (rust/py/plant.rs) ---

# --- control and simulation (rust/py/control.rs, rust/py/sim.rs) ---
