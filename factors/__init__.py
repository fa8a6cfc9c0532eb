"""Custom GTSAM factors of pipeslam, installed as ``pipeslam.factors``.

One module per factor; each has the error function with analytic Jacobians,
the maths and frames in its docstring, and a ``make_<name>_factor`` constructor.
"""
