"""qolo-hil firmware side: the controller that runs on the vehicle.

Never imports :mod:`hil`, Rerun or test code.
"""

__version__ = "0.1.0"
