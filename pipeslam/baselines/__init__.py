"""LiDAR baselines that pipeslam's estimate is compared with (``pipeslam bench``).

Each is a library function that returns a :class:`pipeslam.products.RunProducts`
(the base trajectory in the map frame plus the map points), so that the same
analysis and outputs can be run on it as on the main method.
"""

from pipeslam.baselines.common import level_first_pose
from pipeslam.baselines.kiss_icp import kiss_icp_config, run_kiss_icp
from pipeslam.baselines.two_step import run_two_step

__all__ = ["kiss_icp_config", "level_first_pose", "run_kiss_icp", "run_two_step"]
