"""Controllers built on the stack: the admittance force controller and the control loop."""

from wbc.control.admittance import AdmittanceController, AdmittanceGains, ForceStatus

__all__ = ["AdmittanceController", "AdmittanceGains", "ForceStatus"]
