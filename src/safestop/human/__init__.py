"""Human model: six swept-sphere lines (SSLs) on a kinematic tree, and their motion.

Public API
----------
SSL_NAMES
    SSL order: chest, head, upper arms (left, right), forearms (left, right).
HumanBody
    Body dimensions and radii; SSL end points for a planar pose.
HumanSSLs
    SSL end points, radii and names at one time (or many).
HumanMotion
    Abstract base of human motions.
WalkingMotion
    Default scenario: walking back and forth along a line next to the robot.
ReplayMotion
    Recorded SSL end points from CSV, linearly interpolated.
"""

from .body import SSL_NAMES, HumanBody
from .motion import HumanMotion, HumanSSLs, ReplayMotion, WalkingMotion

__all__ = [
    "SSL_NAMES",
    "HumanBody",
    "HumanMotion",
    "HumanSSLs",
    "ReplayMotion",
    "WalkingMotion",
]
