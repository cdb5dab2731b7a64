"""The output layer: transactional output files (`files`), the Rerun recording (`recording`, the
only module that knows Rerun), tables/JSON/CSV (`report`) and learning-curve plots (`plot`).
Imports scenario and below.
"""
