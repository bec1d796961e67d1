"""CTRE Talon SRX light backend (``talon-srx``): PWM duty to an LED bar over CAN with python-can.

``frames`` holds the CAN frame layouts (from ``talon_srx.dbc``), ``light`` the
:class:`~hardware.talon.light.TalonSrxLight` backend. The CAN-level simulated Talon lives in
:mod:`lightwell.hardware.sim.talon`. Submodules are imported on use, so this package imports without
python-can.
"""
