"""The inner-loop controllers by name, in the order `--controller all` flies them: the paper's three, then
ours (esmc: sliding mode with an extended state observer and a delay predictor). A module of its own, so
the command line lists them without loading the controllers (their estimator pulls in filterpy)."""

CONTROLLERS = ("iasmc", "smc", "pid", "esmc")
