"""The solved DDP as a controller FMU and the closed loop as an SSP system.

Between ``dp`` (the decision, :mod:`phev_cosim.dp.controller`) and ``fmu`` (the plant's simulator)
on one side and ``validation`` on the other: it imports both, and the export command
(:mod:`phev_cosim.validation.policy_export`) imports it. NumPy only at run time: the policy FMU
bundles it.
"""
