"""The learners: networks, replay, optimiser, TD targets, SAC, AWAC, the success classifier.

They import nothing from the run config, the experiment or the CLI."""
