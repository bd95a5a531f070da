"""Blocks of the paper's Fig. 2 that are not the vehicle: allocation, disturbance, references,
controllers, and the function that wires them."""

from .allocator import SATURATIONS, allocation_matrix, allocator, saturate
from .disturbance import disturbance, no_disturbance, paper_disturbance

__all__ = [
    "allocator", "allocation_matrix", "saturate", "SATURATIONS",
    "disturbance", "paper_disturbance", "no_disturbance",
]
