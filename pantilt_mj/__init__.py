"""pantilt-mj: a MuJoCo testbed for the acceleration-based hybrid learning-adaptive controller of Han & Unel."""

__version__ = "0.1.0"
