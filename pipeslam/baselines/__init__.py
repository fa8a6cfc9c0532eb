"""LiDAR baselines that pipeslam's estimate is compared with (``pipeslam bench``);
both take LiDAR scans or laser-ring frames (stacked into scans by
:mod:`pipeslam.baselines.ring_scans`).

Each is a library function that returns a :class:`pipeslam.products.RunProducts`
(the base trajectory in the map frame plus the map points), so that the same
analysis and outputs can be run on it as on the main method.
"""

from pipeslam.baselines.common import ScanSource, level_first_pose, scan_source
from pipeslam.baselines.kiss_icp import kiss_icp_config, run_kiss_icp
from pipeslam.baselines.ring_scans import ring_scans
from pipeslam.baselines.two_step import run_two_step

__all__ = [
    "ScanSource",
    "kiss_icp_config",
    "level_first_pose",
    "ring_scans",
    "run_kiss_icp",
    "run_two_step",
    "scan_source",
]
