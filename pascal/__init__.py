"""SimTwo Pascal scripts, run headless: a Free Pascal host compiles a ``control.pas`` unchanged
with SimTwo's script functions and runs it in lock-step with the Python sim (docs/pascal.md).
May import scenes, estimator, bridge and sim."""
