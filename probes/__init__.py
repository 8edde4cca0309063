"""dlonid's reliability probe harness (issue #17): bad input, hostile names, interrupts, kills,
concurrent runs. Run it with ``python probes/run.py``; see probes/README.md."""
