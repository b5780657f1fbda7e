"""plan-kg: neuro-symbolic procedural planning with commonsense prompting (PLAN) over ConceptNet.

``get_planner(...)`` builds a ``Planner`` from plugin names (``Planner(...)`` itself takes the objects).
"""

import importlib.metadata

from plan_kg.planner import Plan, Planner
from plan_kg.plugins import get_planner
from plan_kg.settings import Settings
from plan_kg.state import PlanState

__version__ = importlib.metadata.version("plan-kg")
__all__ = ["Plan", "PlanState", "Planner", "Settings", "__version__", "get_planner"]
