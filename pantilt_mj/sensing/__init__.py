"""The sensing layer: encoder emulation (`encoder`), the cascaded high-gain observer (`observer`,
eq 1-4) and the estimator report (`estimators`). Pure numerics; imports the ground floor only.
"""
