"""Work built on the engine: bench, sweeps, searches, tuning and the paper's reproduction."""
