"""SimTwo's script API in Python, grouped as SimTwo groups it (spec §4.6, funclist.txt).

Each module holds one group as a mixin over `base.APIBase`; `sim.simtwo_api.SimTwoAPI`
composes them. Names, argument names and units are SimTwo's, on purpose, so that a
``control.pas`` ports line by line and the headless Pascal host can call them by name.
May import scenes and the sim's physics modules (motor, physics, sensors); never the sim's
loop (simulator), bridge, estimator or pascal.
"""
