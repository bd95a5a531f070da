"""Blocks that carry signals to another process (the MAVLink link). pymavlink is imported only
here, never on ``import auvtrack``."""
