"""The bottom layer: errors, the reach-avoid backups, outcomes, batching, metrics, config, models.

Nothing here imports another salt_ros package; every other package may import from here.
"""
