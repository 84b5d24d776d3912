"""model stage: the symbolic valve, chambers, mechanics and the feedback-linearization law.

``build_plant(cfg) -> PlantModel`` is the entry point; ``design_equivalent_mass_kg(cfg)`` the
eq. (5) mass.
"""

from .mechanics import design_equivalent_mass_kg
from .plant import PlantModel, build_plant
from .valve import ValveFit

__all__ = ["PlantModel", "ValveFit", "build_plant", "design_equivalent_mass_kg"]
