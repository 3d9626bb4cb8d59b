"""Learning: reach-avoid backups, networks, behaviour cloning and value solvers."""
