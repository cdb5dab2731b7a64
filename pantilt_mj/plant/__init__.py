"""The plant layer: the MJCF model and its overrides (`model`), the rigid-body equations the
controllers' nominal models use (`dynamics`, eq 5-6, 16, 18), and an independent reference plant
(`reference`). Imports only the ground floor (`trajectory`, `errors`, `library`).
"""
