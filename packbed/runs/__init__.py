"""One run: its directory, the runner, checkpoints, interrupts, provenance, analysers and report.json."""
