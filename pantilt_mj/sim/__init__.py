"""The simulation layer: one control tick (`tick`: trajectory → plant → encoder → observer →
controller → actuator → record, the one file to read for what a tick does), the Python engine
(`loop`, the only module that knows both MuJoCo and the controller), the compiled engine
(`engine`), the run's record (`record`), its metrics (`metrics`) and scenario events (`events`).
Imports control, sensing, plant and the ground floor.
"""
