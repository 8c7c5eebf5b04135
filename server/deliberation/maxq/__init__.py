"""MAXQ hierarchical reinforcement learning: the task hierarchy and its value tables."""

from server.deliberation.maxq.hierarchy import CHILDREN as CHILDREN
from server.deliberation.maxq.hierarchy import TASK_STATES as TASK_STATES
from server.deliberation.maxq.hierarchy import Primitive as Primitive
from server.deliberation.maxq.hierarchy import StateSpace as StateSpace
from server.deliberation.maxq.hierarchy import Task as Task
from server.deliberation.maxq.hierarchy import human_of as human_of
from server.deliberation.maxq.learner import DecaySchedule as DecaySchedule
from server.deliberation.maxq.learner import MaxQTables as MaxQTables
