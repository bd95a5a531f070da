"""Blocks that carry signals to another process (the MAVLink link). pymavlink is imported only
here, never on ``import auvtrack``.
"""

from .link import LinkError, MavlinkLink, mavlink_link, parse_address

__all__ = ["mavlink_link", "MavlinkLink", "LinkError", "parse_address"]
