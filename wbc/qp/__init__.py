"""The QP layer: plain matrices, no robotics.

A strict-priority (lexicographic) stack of least-squares levels under hard
constraints, solved level by level as dense QPs (:mod:`wbc.qp.hierarchy`), with
interchangeable backends (:mod:`wbc.qp.backends`) and the paper's closed form
(A26-A28) as a reference (:mod:`wbc.qp.closed_form`).
"""

from wbc.qp.backends import BACKENDS, available_backends, make_backend
from wbc.qp.closed_form import paper_closed_form
from wbc.qp.hierarchy import Constraints, HierarchicalSolver, Level, NullSpace, null_space

__all__ = ["BACKENDS", "Constraints", "HierarchicalSolver", "Level", "NullSpace",
           "available_backends", "make_backend", "null_space", "paper_closed_form"]
