"""The scenario layer: the schema of a scenario file (`schema`) and the generated reference
(`docs`). Imports sim and below.
"""

from .schema import Check, Controller, Scenario, Variant, load_scenario, scenario_from_dict

__all__ = ["Check", "Controller", "Scenario", "Variant", "load_scenario", "scenario_from_dict"]
