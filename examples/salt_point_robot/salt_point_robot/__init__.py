"""An example salt_ros task, installed as a plugin: a holonomic point robot among an obstacle."""
