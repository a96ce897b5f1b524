"""Robot models, one module each (the module's name with ``-`` for ``_`` is the model's name).

A robot model describes all N_r robots of a scenario at once (they share one model).
"""
