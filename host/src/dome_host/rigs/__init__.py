"""Where a dome comes from: rig providers (the simulators' ``sim``, a lab's hardware)."""
