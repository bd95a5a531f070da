"""Blocks that carry signals to another process (the MAVLink link, and its ArduSub profile).
pymavlink is imported only here, never on ``import auvtrack``.
"""

from .ardusub import ArduSubLink, ardusub_link
from .ardusub_axes import WrenchAxes
from .link import LinkError, MavlinkLink, link_block, mavlink_link, parse_address

__all__ = ["mavlink_link", "ardusub_link", "link_block", "MavlinkLink", "ArduSubLink", "WrenchAxes", "LinkError",
           "parse_address"]
