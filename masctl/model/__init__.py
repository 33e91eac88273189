"""The model (docs/model.md): the scenario and its network, the plant, faults, controller,
trigger, integrators and metrics, as pure functions over batch-last arrays."""
