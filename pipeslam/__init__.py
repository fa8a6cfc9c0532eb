"""pipeslam: measured, trustworthy 3D models of pipes from inspection-robot recordings.

The layers, data flowing one way::

    io (bags, logs) → frontend (scans, rings) → factors → estimation (graph)
        → analysis (fits, profile, anomalies) → report (files, HTML)

``sim`` makes missions with ground truth; ``evaluation`` scores a run against it.
"""

from pipeslam.config import PipeslamConfig, load_config
from pipeslam.errors import ConfigError, EstimationError, InputError, PipeslamError

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "EstimationError",
    "InputError",
    "PipeslamConfig",
    "PipeslamError",
    "__version__",
    "load_config",
]
