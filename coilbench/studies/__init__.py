"""Studies: experiment protocols and measurement campaigns built on the runner and the backends.

perversion_der       a perversion nucleated in the DER, against the static BVP (solvers.perversion)
perversion_mujoco    the same protocol on a MuJoCo 4 flex rod
stability            stability matrices: every backend at the extremes of its parameter ranges
tradeoff             speed/accuracy ladders and modelling shortcuts
crosscheck_table     the DER against MuJoCo at the belt presets, at two resolutions
"""
