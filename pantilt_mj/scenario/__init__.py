"""The scenario layer: the schema of a scenario file (`schema`) and the generated reference
(`docs`). Imports sim and below. A key's documented default is formatted from the config that owns
it (`LawConfig`, `EncoderConfig`, `ObserverConfig`), never typed a second time; tests/test_scenario_docs.py
fails on a documented default that differs from the code's.
"""

from .schema import Check, Controller, Scenario, Variant, load_scenario, scenario_from_dict

__all__ = ["Check", "Controller", "Scenario", "Variant", "load_scenario", "scenario_from_dict"]
