"""The applications on top of the library: the command line, the paper's reproduction and its
claims report, figures, the benchmark, the SITL runner and the open-loop demo. Nothing below
imports this layer.
"""
