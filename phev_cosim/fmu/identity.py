"""The identity both FMUs of a system carry, so that a policy refuses a plant of another vehicle."""
from __future__ import annotations


def vehicle_id(params) -> int:
    """A 28-bit number from the vehicle file's hash (an FMI Integer, positive; 0 means "not
    delivered"): the plant FMU outputs it, the policy FMU compares it with its own."""
    return int(params.sha256[:7], 16) or 1
