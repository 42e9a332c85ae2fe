"""mjdetumble: post-capture detumbling of a tumbling target by a dual-arm space robot."""

__version__ = "0.1.0"
