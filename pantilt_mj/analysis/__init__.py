"""The analysis layer: the loop linearised (`linear`) and the plant check against the reference
plant (`plantcheck`). They build and run loops through `pantilt_mj.runner`, so they sit above it.
"""
