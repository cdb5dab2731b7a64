"""The output layer: transactional output files (`files`), the Rerun recording (`recording/`, the
only package that knows Rerun: `geometry`, `blueprint`, `writer`, `viewer`), tables/JSON/CSV
(`report`) and learning-curve plots (`plot`). Imports scenario and below (today plant, sim and the
ground floor): it formats what a run produced and computes nothing a controller or a metric needs.
"""
